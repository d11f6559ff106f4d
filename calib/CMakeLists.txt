# raycal_calib: geometry only, from pixel-to-board matches to a generic camera model. Depends on no
# other folder of the project.
raycal_add_library(raycal_calib
  SOURCES
    atomic_file.cc
    json_input.cc
    board.cc
    board_interpolation.cc
    central_init.cc
    ray_pose.cc
    generic_camera.cc
    bundle_adjustment.cc
    statistics.cc
    parametric_camera.cc
    anchor_camera.cc
    anchor_bootstrap.cc
    parametric_fit.cc
    calibrator.cc
    central_kind.cc
    uncertainty.cc
    noncentral_init.cc
    noncentral_kind.cc
    axial_kind.cc
    model_io.cc
    model_selection.cc
    rig_calibrator.cc
    rig_model_io.cc
    ray_clustering.cc
  PUBLIC_DEPS Eigen3::Eigen
  PRIVATE_DEPS Ceres::ceres nlohmann_json::nlohmann_json raycal_cholmod)

# The synthetic rig: analytic cameras and pose plans with their exact matches, for tests, the
# renderer and `raycal evaluate`, and the comparison of a model with them (ground_truth_error);
# not part of calibration.
raycal_add_library(raycal_synthetic
  SOURCES
    synthetic/analytic_camera.cc
    synthetic/synthetic_rig.cc
    ground_truth_error.cc
  PUBLIC_DEPS raycal_calib Eigen3::Eigen)

# Synthetic scenes shared by calib/'s tests and benchmarks.
raycal_add_library(raycal_calib_testing SOURCES testing/synthetic_scene.cc PUBLIC_DEPS raycal_synthetic)

raycal_add_test(calib board SOURCES board_test.cc DEPS raycal_calib)
raycal_add_test(calib board_interpolation SOURCES board_interpolation_test.cc DEPS raycal_calib)
raycal_add_test(calib atomic_file SOURCES atomic_file_test.cc DEPS raycal_calib)
raycal_add_test(calib json_input SOURCES json_input_test.cc DEPS raycal_calib nlohmann_json::nlohmann_json)
raycal_add_test(calib analytic_camera SOURCES synthetic/analytic_camera_test.cc DEPS raycal_synthetic)
raycal_add_test(calib synthetic_rig SOURCES synthetic/synthetic_rig_test.cc DEPS raycal_synthetic)
raycal_add_test(calib generic_camera SOURCES generic_camera_test.cc DEPS raycal_calib)
raycal_add_test(calib bundle_adjustment SOURCES bundle_adjustment_test.cc DEPS raycal_calib)
raycal_add_test(calib anchor_camera SOURCES anchor_camera_test.cc DEPS raycal_calib_testing)
raycal_add_test(calib calibrator SOURCES calibrator_test.cc DEPS raycal_calib_testing)
raycal_add_test(calib parametric_fit SOURCES parametric_fit_test.cc DEPS raycal_synthetic opencv_calib3d)
raycal_add_test(calib uncertainty SOURCES uncertainty_test.cc DEPS raycal_calib_testing)
raycal_add_test(calib model_io SOURCES model_io_test.cc DEPS raycal_calib)
raycal_add_test(calib model_selection SOURCES model_selection_test.cc DEPS raycal_calib_testing nlohmann_json::nlohmann_json)
raycal_add_test(calib rig_calibrator SOURCES rig_calibrator_test.cc DEPS raycal_synthetic)
raycal_add_test(calib ray_clustering SOURCES ray_clustering_test.cc DEPS raycal_synthetic)
raycal_add_test(calib rig_model_io SOURCES rig_model_io_test.cc DEPS raycal_calib nlohmann_json::nlohmann_json)
raycal_add_test(calib central_init SOURCES central_init_test.cc DEPS raycal_calib_testing)
raycal_add_test(calib noncentral_init SOURCES noncentral_init_test.cc DEPS raycal_calib)
raycal_add_test(calib noncentral_kind SOURCES noncentral_kind_test.cc DEPS raycal_calib_testing)
raycal_add_test(calib axial_kind SOURCES axial_kind_test.cc DEPS raycal_calib_testing)
raycal_add_test(calib ground_truth_error SOURCES ground_truth_error_test.cc DEPS raycal_calib_testing)
raycal_add_test(calib ray_pose SOURCES ray_pose_test.cc DEPS raycal_calib_testing)
raycal_add_benchmark(calib_init SOURCES calib_init_benchmark.cc DEPS raycal_calib_testing)
raycal_add_benchmark(calibrate SOURCES calibrator_benchmark.cc DEPS raycal_calib_testing)
