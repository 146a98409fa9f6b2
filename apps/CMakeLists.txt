# `omni` is a small front (front.cc) that executes the tool running the command typed; each tool
# links only the modules its commands use, so no command loads the libraries of the others
# (`omni --help` loads none; `omni eval ate` no Ceres or OctoMap). The command -> tool table is
# src/command_table.h.

# omni_add_tool(<tool> REGISTER <function> SOURCES ... DEPS ...) -> the executable omni-<tool>.
set(OMNI_TOOLS "")
function(omni_add_tool tool)
  cmake_parse_arguments(ARG "" "REGISTER" "SOURCES;DEPS" ${ARGN})
  set(target omni-${tool})
  add_executable(${target} src/tool_main.cc ${ARG_SOURCES})
  target_compile_definitions(${target} PRIVATE OMNI_TOOL_REGISTER=${ARG_REGISTER})
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} omni::core CLI11::CLI11)
  target_link_options(${target} PRIVATE -Wl,--as-needed)
  omni_target_defaults(${target})
  set(OMNI_TOOLS ${OMNI_TOOLS} ${target} PARENT_SCOPE)
endfunction()

omni_add_tool(calib REGISTER RegisterCalibCommands SOURCES src/cmd_calib.cc DEPS omni::calibration omni::formats)
omni_add_tool(calib-files REGISTER RegisterCalibCommands SOURCES src/cmd_calib.cc DEPS omni::formats)
target_compile_definitions(omni-calib-files PRIVATE OMNI_CALIB_FILES_ONLY)
omni_add_tool(camera REGISTER RegisterCameraCommands SOURCES src/cmd_camera.cc)
omni_add_tool(log REGISTER RegisterLogCommands SOURCES src/cmd_log.cc DEPS omni::formats)
omni_add_tool(convert REGISTER RegisterConvertCommands SOURCES src/cmd_convert.cc DEPS omni::formats)
omni_add_tool(eval REGISTER RegisterEvalCommands SOURCES src/cmd_eval.cc DEPS omni::evaluation omni::formats)
omni_add_tool(eval-trajectory REGISTER RegisterEvalCommands SOURCES src/cmd_eval.cc DEPS omni::evaluation omni::formats)
target_compile_definitions(omni-eval-trajectory PRIVATE OMNI_EVAL_TRAJECTORY_ONLY)
omni_add_tool(sim REGISTER RegisterSimCommands SOURCES src/cmd_sim.cc DEPS omni::sim omni::calibration)
omni_add_tool(depth REGISTER RegisterDepthCommands SOURCES src/cmd_depth.cc DEPS omni::depth)
omni_add_tool(vio REGISTER RegisterVioCommands SOURCES src/cmd_vio.cc DEPS omni::vio)
omni_add_tool(batch REGISTER RegisterBatchCommands SOURCES src/cmd_batch.cc DEPS omni::batch)
omni_add_tool(record REGISTER RegisterRecordCommands SOURCES src/cmd_record.cc DEPS omni::recorder omni::viewer)
omni_add_tool(live REGISTER RegisterLiveCommands SOURCES src/cmd_live.cc DEPS omni::live omni::recorder)
omni_add_tool(view REGISTER RegisterViewCommands SOURCES src/cmd_view.cc DEPS omni::viewer omni::formats)

add_executable(omni src/front.cc)
target_link_libraries(omni PRIVATE omni::core)
target_link_options(omni PRIVATE -Wl,--as-needed)
omni_target_defaults(omni)
add_dependencies(omni ${OMNI_TOOLS})  # Building `omni` builds the tools it runs.
set(OMNI_TOOLS ${OMNI_TOOLS} PARENT_SCOPE)
