# raycal_acquire: grid detection, dense pixel-to-board matching, coverage, captured sets, the
# image renderer of the synthetic rig and the capture session.
raycal_add_library(raycal_acquire
  SOURCES
    detection.cc
  PUBLIC_DEPS raycal_calib raycal_drivers opencv_core opencv_imgproc opencv_imgcodecs)
