# The trigger MCU's wire protocol and trigger scheduler: portable C, built here for the host-side
# decoder (and its tests); the same sources build for the MCU.
add_library(omni_firmware STATIC src/wire.c)
add_library(omni::firmware ALIAS omni_firmware)
target_include_directories(omni_firmware PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                                $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
set_target_properties(omni_firmware PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON POSITION_INDEPENDENT_CODE ON
                                               EXPORT_NAME firmware)
omni_install_library(omni_firmware)
target_compile_options(omni_firmware PRIVATE -Wall -Wextra -Wpedantic -Wconversion)
if(OMNI_SANITIZE)
  target_compile_options(omni_firmware PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer)
endif()
if(OMNI_SANITIZE_THREAD)
  target_compile_options(omni_firmware PRIVATE -fsanitize=thread)
endif()
