%YAML:1.0
---
# reefmesh stereo calibration: X_right = R * X_left + T, T in metres
image_width: 640
image_height: 480
K1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 5.3341652746401485e+02, 0., 3.4253519276686058e+02, 0.,
       5.3344178759904980e+02, 2.3472554714407926e+02, 0., 0., 1. ]
D1: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -2.8197019175124111e-01, 3.8850791957541909e-02,
       1.2091480102055761e-03, -1.2630682323165994e-04,
       1.1910205945921842e-01 ]
K2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 5.3702285396073808e+02, 0., 3.2743495871810194e+02, 0.,
       5.3660309443711276e+02, 2.4988891656129161e+02, 0., 0., 1. ]
D2: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -2.9622151473000280e-01, 1.3920178200823566e-01,
       -5.0009159383330938e-04, 9.8858624714811112e-05,
       -4.9320726701448034e-02 ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 9.9998498726805607e-01, 3.5339976846638908e-03,
       4.1876125501931934e-03, -3.5040637457141488e-03,
       9.9996841246327317e-01, -7.1341161293484445e-03,
       -4.2126922237112237e-03, 7.1193353654570978e-03,
       9.9996578355870880e-01 ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -8.3176370512037939e-02, 9.1976943345383378e-04,
       -1.1816289242173716e-04 ]
rms_px: 2.1505833289678838e-01
...
---
software: reefmesh
software_version: "0.1.0"
date: "2026-12-22T17:34:39Z"
board_cols: 9
board_rows: 6
square_m: 2.5000000000000001e-02
distortion_model: k1k2p1p2k3
stereo_intrinsics: refine
left_rms_px: 1.9543363154427235e-01
right_rms_px: 2.0702746321554397e-01
mean_rectified_dy_px: 1.3113951520998010e-01
views:
   -
      name: "left01.jpg/right01.jpg"
      left_px: 2.0667576479315555e-01
      right_px: 2.0955716419779200e-01
   -
      name: "left02.jpg/right02.jpg"
      left_px: 1.8561769278799331e-01
      right_px: 2.1322034786242305e-01
   -
      name: "left03.jpg/right03.jpg"
      left_px: 2.2851117248346417e-01
      right_px: 2.0206527080416667e-01
   -
      name: "left04.jpg/right04.jpg"
      left_px: 2.0056841610225498e-01
      right_px: 2.1783565773943098e-01
   -
      name: "left05.jpg/right05.jpg"
      left_px: 2.1646191264911374e-01
      right_px: 2.2124254925847775e-01
   -
      name: "left06.jpg/right06.jpg"
      left_px: 1.8948120482043571e-01
      right_px: 1.8874220851961804e-01
   -
      name: "left07.jpg/right07.jpg"
      left_px: 2.0165282648657731e-01
      right_px: 1.9714260899007996e-01
   -
      name: "left08.jpg/right08.jpg"
      left_px: 3.1446951428431824e-01
      right_px: 2.8835608012832536e-01
   -
      name: "left09.jpg/right09.jpg"
      left_px: 1.9847638063100456e-01
      right_px: 2.4178203206117230e-01
   -
      name: "left11.jpg/right11.jpg"
      left_px: 1.7243412954020162e-01
      right_px: 2.0255856576676906e-01
   -
      name: "left12.jpg/right12.jpg"
      left_px: 2.0493400077348245e-01
      right_px: 2.3593890069636908e-01
   -
      name: "left13.jpg/right13.jpg"
      left_px: 1.9626155565451911e-01
      right_px: 2.1381077805703469e-01
   -
      name: "left14.jpg/right14.jpg"
      left_px: 1.8041655844690979e-01
      right_px: 2.0800136993784168e-01
dropped_views:
   []
