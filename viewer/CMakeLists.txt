# The Foxglove WebSocket viewer (issue #45): a server on websocketpp + standalone asio (header-only,
# Debian's libwebsocketpp-dev and libasio-dev), the protocol's client-message parser (fuzzed), and
# the log player behind `omni view`.
find_package(Threads REQUIRED)
find_path(OMNI_WEBSOCKETPP_INCLUDE websocketpp/server.hpp REQUIRED)
find_path(OMNI_ASIO_INCLUDE asio.hpp REQUIRED)
omni_add_library(viewer
  SOURCES
    src/protocol.cc
    src/server.cc
    src/log_player.cc
    src/rig_stream.cc
  PUBLIC_DEPS omni::core omni::formats
  PRIVATE_DEPS nlohmann_json::nlohmann_json fmt::fmt Threads::Threads opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(omni_viewer SYSTEM PRIVATE ${OMNI_WEBSOCKETPP_INCLUDE} ${OMNI_ASIO_INCLUDE})
target_include_directories(omni_viewer PRIVATE ${OpenCV_INCLUDE_DIRS})
