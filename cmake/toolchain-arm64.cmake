# Cross build for arm64 (the robot's computer: Jetson Orin NX, Raspberry Pi 5, any Debian arm64)
# with Debian's aarch64-linux-gnu cross compiler against an arm64 sysroot holding the -dev
# packages (scripts/build-arm64 makes it with mmdebstrap). Tests run under qemu-user.
#   cmake -DCMAKE_TOOLCHAIN_FILE=cmake/toolchain-arm64.cmake -DOMNI_ARM64_SYSROOT=/path/to/sysroot ...
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
if(NOT OMNI_ARM64_SYSROOT)
  set(OMNI_ARM64_SYSROOT $ENV{OMNI_ARM64_SYSROOT})
endif()
if(NOT OMNI_ARM64_SYSROOT)
  message(FATAL_ERROR "toolchain-arm64: set OMNI_ARM64_SYSROOT to the arm64 sysroot (scripts/build-arm64 makes one)")
endif()
set(OMNI_ARM64_SYSROOT ${OMNI_ARM64_SYSROOT} CACHE PATH "arm64 sysroot")
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES OMNI_ARM64_SYSROOT)  # try_compile re-reads this file.
set(CMAKE_SYSROOT ${OMNI_ARM64_SYSROOT})
set(CMAKE_FIND_ROOT_PATH ${OMNI_ARM64_SYSROOT})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)
# pkg-config reads the sysroot's .pc files and prefixes their paths with it.
set(ENV{PKG_CONFIG_SYSROOT_DIR} ${OMNI_ARM64_SYSROOT})
set(ENV{PKG_CONFIG_LIBDIR} ${OMNI_ARM64_SYSROOT}/usr/lib/aarch64-linux-gnu/pkgconfig:${OMNI_ARM64_SYSROOT}/usr/share/pkgconfig)
# Test discovery and ctest run the arm64 executables through qemu-user with the sysroot's libraries.
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64-static;-L;${OMNI_ARM64_SYSROOT})
