# Install rules and the Debian package (CPack).
#   bin/omni                                  the command (a front that executes the tool of a command)
#   libexec/omnikit/omni-<tool>               the tools (apps/src/command_table.h)
#   share/omnikit/hw/...                      the reference rig, its configs and the calibration targets (found from bin/omni)
#   share/omnikit/batch_vio/presets/          the VIO presets
#   share/doc/omnikit/                        docs/ (guides, reference, design, results)
#   /etc/omnikit/live.yaml                    the live config the service reads (<prefix>/etc/omnikit
#                                             for a prefix other than /usr)
#   lib/systemd/system/omnikit-live.service   `omni live` as a service
#   include/, lib/*.a, lib/cmake/OmniKit/     find_package(OmniKit) (component dev)
include(CMakePackageConfigHelpers)

set(OMNI_INSTALL_DATA_DIR ${CMAKE_INSTALL_DATADIR}/omnikit)
install(TARGETS omni RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
install(TARGETS ${OMNI_TOOLS} RUNTIME DESTINATION ${CMAKE_INSTALL_LIBEXECDIR}/omnikit COMPONENT runtime)
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/hw DESTINATION ${OMNI_INSTALL_DATA_DIR} COMPONENT runtime)
install(FILES ${CMAKE_CURRENT_SOURCE_DIR}/README.md DESTINATION ${OMNI_INSTALL_DATA_DIR} COMPONENT runtime)
# The VIO presets (omni vio --config batch_vio/presets/fine.yaml from any folder) and the guides.
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/batch_vio/presets DESTINATION ${OMNI_INSTALL_DATA_DIR}/batch_vio COMPONENT runtime)
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DATADIR}/doc/omnikit COMPONENT runtime)

# The service and its config name absolute paths of the prefix they are installed under (/usr in
# the .deb, --prefix of cmake --install), so they are written at install time: live.yaml is
# hw/omninxt/live.yaml with its rig files named by absolute path (its own relative names would
# resolve against the config folder), under /etc for the /usr prefix and <prefix>/etc otherwise.
install(CODE "
  set(_prefix \"\${CMAKE_INSTALL_PREFIX}\")
  if(_prefix STREQUAL \"/usr\")
    set(_etc /etc/omnikit)
  else()
    set(_etc \"\${_prefix}/etc/omnikit\")
  endif()
  set(_rig \"\${_prefix}/${OMNI_INSTALL_DATA_DIR}/hw/omninxt\")
  file(READ \"${CMAKE_CURRENT_SOURCE_DIR}/hw/omninxt/live.yaml\" _live)
  string(REPLACE \"camchain: fisheye_cams.yaml\" \"camchain: \${_rig}/fisheye_cams.yaml\" _live \"\${_live}\")
  string(REPLACE \"imu_calibration: imu.yaml\" \"imu_calibration: \${_rig}/imu.yaml\" _live \"\${_live}\")
  file(WRITE \"\$ENV{DESTDIR}\${_etc}/live.yaml\" \"\${_live}\")
  set(OMNI_BIN \"\${_prefix}/${CMAKE_INSTALL_BINDIR}/omni\")
  set(OMNI_LIVE_YAML \"\${_etc}/live.yaml\")
  set(OMNI_README \"\${_prefix}/${OMNI_INSTALL_DATA_DIR}/README.md\")
  configure_file(\"${CMAKE_CURRENT_SOURCE_DIR}/packaging/omnikit-live.service.in\"
                 \"\$ENV{DESTDIR}\${_prefix}/lib/systemd/system/omnikit-live.service\" @ONLY)
  message(STATUS \"Installing: \$ENV{DESTDIR}\${_etc}/live.yaml, \$ENV{DESTDIR}\${_prefix}/lib/systemd/system/omnikit-live.service\")
" COMPONENT runtime)

# find_package(OmniKit)
install(EXPORT OmniKitTargets NAMESPACE OmniKit:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/OmniKit COMPONENT dev)
configure_package_config_file(${CMAKE_CURRENT_SOURCE_DIR}/cmake/OmniKitConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/OmniKitConfig.cmake INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/OmniKit
  PATH_VARS OMNI_INSTALL_DATA_DIR)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/OmniKitConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/OmniKitConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/OmniKitConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/OmniKit COMPONENT dev)

# Debian package: scripts/package -> omnikit_<version>_<arch>.deb (runtime and dev in one package:
# the archives are ~10 MB); dependencies from dpkg-shlibdeps on bin/omni and the tools.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME omnikit)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "OmniKit maintainers <omnikit@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Visual-inertial odometry and dense depth for four-fisheye aerial robots")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${CMAKE_CURRENT_BINARY_DIR}/packaging/conffiles)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/packaging/conffiles "/etc/omnikit/live.yaml\n")  # Kept over upgrades when edited.
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
set(CPACK_COMPONENTS_ALL runtime dev)
set(CPACK_DEB_COMPONENT_INSTALL OFF)
include(CPack)
