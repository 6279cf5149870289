% Writes the MAT-file fixtures of tests/io/mat_import_test.cc with GNU Octave:
%   cd tests/data/matlab && octave --no-gui --quiet make_fixture.m
%
% Each file holds what MATLAB's toStruct(stereoParams) returns for a stereoParameters object
% (the class object itself cannot be read outside MATLAB), in MATLAB's conventions:
%   IntrinsicMatrix = K' (row-vector convention), pixel centres 1-based,
%   RotationOfCamera2 / TranslationOfCamera2 with x2_row = x1_row * R + t, WorldUnits 'mm'.
% stereo_params.mat uses the R2014a-R2022a layout (IntrinsicMatrix); stereo_params_k.mat the
% R2022b+ layout (K, the usual column-vector intrinsic matrix).
%
% Both also hold check data computed the MATLAB way, independent of the importer: 3-D points in
% camera 1 (mm) and their pixels in both cameras (1-based, with lens distortion), so a test can
% project the points with OpenCV and the imported calibration and compare.

1;

function p = matlab_project(points_mm, R_row, t_row, intrinsic_row, radial, tangential)
  % MATLAB's worldToImage for points already in camera 1: row convention throughout.
  c = points_mm * R_row + t_row;
  x = c(:, 1) ./ c(:, 3);
  y = c(:, 2) ./ c(:, 3);
  r2 = x .^ 2 + y .^ 2;
  k = [radial(:)' zeros(1, 3 - numel(radial))];
  radial_factor = 1 + k(1) * r2 + k(2) * r2 .^ 2 + k(3) * r2 .^ 3;
  xd = x .* radial_factor + 2 * tangential(1) * x .* y + tangential(2) * (r2 + 2 * x .^ 2);
  yd = y .* radial_factor + tangential(1) * (r2 + 2 * y .^ 2) + 2 * tangential(2) * x .* y;
  h = [xd yd ones(size(xd))] * intrinsic_row;
  p = h(:, 1:2) ./ h(:, 3);
end

function R = axis_angle(axis, angle_rad)
  a = axis(:) / norm(axis);
  S = [0 -a(3) a(2); a(3) 0 -a(1); -a(2) a(1) 0];
  R = eye(3) + sin(angle_rad) * S + (1 - cos(angle_rad)) * S * S;
end

function cam = camera_struct(K, radial, tangential, units, layout)
  % Fields of toStruct(cameraParameters); K is the usual column-vector intrinsic matrix with
  % 1-based principal point.
  cam = struct();
  cam.ImageSize = [1080 1920];  % [rows cols]
  cam.RadialDistortion = radial;
  cam.TangentialDistortion = tangential;
  cam.WorldUnits = units;
  cam.EstimateSkew = false;
  cam.NumRadialDistortionCoefficients = numel(radial);
  cam.EstimateTangentialDistortion = true;
  cam.RotationVectors = zeros(0, 3);
  cam.TranslationVectors = zeros(0, 3);
  cam.WorldPoints = zeros(0, 2);
  cam.ReprojectionErrors = zeros(0, 2);
  cam.DetectedKeypoints = false(0, 0);
  if strcmp(layout, 'intrinsic_matrix')
    cam.IntrinsicMatrix = K';
  else
    cam.K = K;
  end
  cam.Version = '1.1';
end

K1 = [1402.5 0 960.5; 0 1398.25 540.25; 0 0 1];
K2 = [1410.0 0 955.75; 0 1405.75 545.5; 0 0 1];
radial1 = [-0.21 0.085 -0.012];
tangential1 = [0.0011 -0.0007];
radial2 = [-0.19 0.07];
tangential2 = [-0.0004 0.0009];
% right_from_left in the usual column convention, X2 = R * X1 + T; MATLAB stores the transposes.
R = axis_angle([0.1 1 0.05], 2 * pi / 180);
T = [-120.5; 1.25; -2.5];  % mm

points_mm = [0 0 1000; -300 -200 1500; 250 180 900; 400 -250 2000; -150 300 1200; 50 -60 3000];
check_points_cam1_mm = points_mm;
check_pixels_cam1 = matlab_project(points_mm, eye(3), [0 0 0], K1', radial1, tangential1);
check_pixels_cam2 = matlab_project(points_mm, R', T', K2', radial2, tangential2);

layouts = {'intrinsic_matrix', 'k'};
files = {'stereo_params.mat', 'stereo_params_k.mat'};
units = {'mm', 'millimeters'};
for i = 1:2
  stereoParams = struct();
  stereoParams.CameraParameters1 = camera_struct(K1, radial1, tangential1, units{i}, layouts{i});
  stereoParams.CameraParameters2 = camera_struct(K2, radial2, tangential2, units{i}, layouts{i});
  stereoParams.RotationOfCamera2 = R';
  stereoParams.TranslationOfCamera2 = T';
  stereoParams.Version = '1.2';
  save('-v7', files{i}, 'stereoParams', 'check_points_cam1_mm', 'check_pixels_cam1', ...
       'check_pixels_cam2');
end
