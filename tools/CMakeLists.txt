# raycal_tools: the subcommands as library functions; the `raycal` program only dispatches.
raycal_add_library(raycal_tools
  SOURCES
    calibrate_command.cc
    capture_command.cc
    command.cc
    command_table.cc
    detect_command.cc
    devices_command.cc
    eval_detect_command.cc
    evaluate_command.cc
    evaluate_noncentral.cc
    evaluate_rig.cc
    evaluate_synthetic.cc
    export_command.cc
    opencv_baseline.cc
    project_command.cc
    render_command.cc
    report_command.cc
    undistort_command.cc
    unproject_command.cc
    version_command.cc
    serve_gige_command.cc
  PUBLIC_DEPS raycal_acquire raycal_calib raycal_drivers CLI11::CLI11
  PRIVATE_DEPS Ceres::ceres nlohmann_json::nlohmann_json)
target_compile_definitions(raycal_tools PRIVATE RAYCAL_VERSION="${PROJECT_VERSION}")
# cv::omnidir (opencv_contrib ccalib) for the evaluation baseline; only `raycal evaluate` uses it.
find_package(OpenCV REQUIRED COMPONENTS ccalib calib3d)
target_link_libraries(raycal_tools PRIVATE opencv_ccalib opencv_calib3d)

add_executable(raycal raycal_main.cc)
target_link_libraries(raycal PRIVATE raycal_tools)

raycal_add_test(tools devices_command SOURCES devices_command_test.cc DEPS raycal_tools opencv_imgcodecs)
raycal_add_test(tools detect_command SOURCES detect_command_test.cc DEPS raycal_tools)
raycal_add_test(tools calibrate_command SOURCES calibrate_command_test.cc DEPS raycal_tools TIMEOUT 600)
raycal_add_test(tools evaluate_command SOURCES evaluate_command_test.cc DEPS raycal_tools)
raycal_add_test(tools undistort_command SOURCES undistort_command_test.cc DEPS raycal_tools opencv_calib3d)
# The exports read by their consumers (OpenCV's, mrcal's and PyYAML's Python, Debian's /usr/bin/python3).
raycal_add_test(tools export_command SOURCES export_command_test.cc DEPS raycal_tools raycal_synthetic nlohmann_json::nlohmann_json)
target_compile_definitions(test_tools_export_command PRIVATE
  RAYCAL_EXPORT_CONSUMERS_PY="${CMAKE_CURRENT_SOURCE_DIR}/export_command_test.py")
raycal_add_test(tools report_command SOURCES report_command_test.cc DEPS raycal_tools raycal_calib_testing)
raycal_add_benchmark(undistort SOURCES undistort_command_benchmark.cc DEPS raycal_tools raycal_synthetic)
# The real rig (caliscope_4cam_charuco), whole `raycal calibrate`; skipped without the dataset.
raycal_add_benchmark(calibrate_rig SOURCES calibrate_rig_benchmark.cc DEPS raycal_tools)
