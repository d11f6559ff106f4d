# raycal_calib: geometry only, from pixel-to-board matches to a generic camera model. Depends on no
# other folder of the project.
raycal_add_library(raycal_calib
  SOURCES
    atomic_file.cc
    board.cc
  PUBLIC_DEPS Eigen3::Eigen)

raycal_add_test(calib board SOURCES board_test.cc DEPS raycal_calib)
raycal_add_test(calib atomic_file SOURCES atomic_file_test.cc DEPS raycal_calib)
