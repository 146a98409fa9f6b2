add_executable(omni
  src/main.cc
  src/cmd_calib.cc
  src/cmd_camera.cc
  src/cmd_log.cc
  src/cmd_convert.cc
  src/cmd_eval.cc
  src/cmd_sim.cc
  src/cmd_depth.cc
  src/cmd_vio.cc
  src/cmd_batch.cc
  src/cmd_record.cc
  src/cmd_live.cc)
target_link_libraries(omni PRIVATE omni::core omni::formats omni::evaluation omni::sim omni::depth omni::vio omni::batch omni::recorder omni::live CLI11::CLI11)
omni_target_defaults(omni)
