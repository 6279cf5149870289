<?xml version="1.0"?>
<opencv_storage>
<image_size>
  640 480</image_size>
<M1 type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    5.3480326845051309e+02 0. 3.3568643204394891e+02 0.
    5.3480326845051309e+02 2.4066183054066337e+02 0. 0. 1.</data></M1>
<D1 type_id="opencv-matrix">
  <rows>8</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>
    2.9589439552724328e-01 -1.0354662043042675e+00 0. 0. 0. 1.0e-02 -2.0e-02 3.0e-03</data></D1>
<M2 type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    5.3480326845051309e+02 0. 3.3455744527912015e+02 0.
    5.3480326845051309e+02 2.4205324573376600e+02 0. 0. 1.</data></M2>
<D2 type_id="opencv-matrix">
  <rows>8</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>
    -1.6916358306948096e-01 -1.1214173641213163e-01 0. 0. 0. 0. 0. 0.</data></D2>
<R type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    1. 0. 0. 0. 1. 0. 0. 0. 1.</data></R>
<T type_id="opencv-matrix">
  <rows>1</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    -0.025 0. 0.</data></T>
<rms_px>0.42</rms_px>
</opencv_storage>
