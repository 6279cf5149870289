# reefmesh default configuration. Every option, with its default. Each section maps one to one
# onto a stage's Options struct (named in the comment); keys left out of a file keep these
# defaults, an unknown key is an error. Override one key on the command line with
#   --set section.key=value     e.g. --set enhance.clahe.clip_limit=0.02

# Contrast enhancement before feature detection (EnhanceOptions, src/enhance/enhance.h).
enhance:
  # none | he (global histogram equalisation) | stretch | clahe
  method: clahe
  # CLAHE with MATLAB adapthisteq semantics (ClaheOptions, src/enhance/clahe.h).
  clahe:
    # Target distribution of each tile's histogram: uniform | exponential | rayleigh
    distribution: uniform
    # Shape parameter of the exponential and rayleigh distributions, > 0 (MATLAB Alpha)
    alpha: 0.4
    # Contrast limit in [0, 1]; 1 disables clipping (MATLAB ClipLimit). The paper's
    # beta = M/N (1 + alpha/100 (S_max - 1)) with alpha = 100 * clip_limit, S_max = nbins.
    clip_limit: 0.01
    # Tile grid [rows, cols], each >= 2 (MATLAB NumTiles)
    num_tiles: [8, 8]
    # Histogram bins, 2 to 65536 (MATLAB NBins)
    nbins: 256
    # Output range: full (the type's range) | original (the input's [min, max])
    range: full
  # Linear contrast stretch between percentiles (StretchOptions), as imadjust(I, stretchlim(I)).
  stretch:
    # Percent of pixels saturated at the dark end
    low_percent: 1.0
    # Percent of pixels saturated at the bright end
    high_percent: 1.0
