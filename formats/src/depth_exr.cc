// OpenEXR depth maps (metres).
#include "omni/formats/pointcloud_io.h"

#include <fmt/format.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>

#include "omni/core/file_util.h"

namespace omni::formats {

Status WriteDepthExr(const std::string& path, const DepthImage& d) {
  if (d.width <= 0 || d.height <= 0 || d.depth.size() != static_cast<size_t>(d.width) * d.height) {
    return InvalidArgumentError(fmt::format("depth image {}x{} with {} values", d.width, d.height, d.depth.size()));
  }
  return ReplaceFileAtomically(path, [&](const std::string& tmp) -> Status {
    try {
      Imf::Header header(d.width, d.height);
      header.compression() = Imf::ZIP_COMPRESSION;
      header.channels().insert("Z", Imf::Channel(Imf::FLOAT));
      Imf::OutputFile file(tmp.c_str(), header);
      Imf::FrameBuffer fb;
      fb.insert("Z", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(const_cast<float*>(d.depth.data())), sizeof(float), sizeof(float) * d.width));
      file.setFrameBuffer(fb);
      file.writePixels(d.height);
    } catch (const std::exception& e) {
      return IoError("cannot write '" + path + "': " + e.what());
    }
    return Status::Ok();
  });
}

Result<DepthImage> ReadDepthExr(const std::string& path) {
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    DepthImage d;
    d.width = dw.max.x - dw.min.x + 1;
    d.height = dw.max.y - dw.min.y + 1;
    std::string channel;
    for (const char* name : {"Z", "Y", "R"}) {
      if (file.header().channels().findChannel(name)) {
        channel = name;
        break;
      }
    }
    if (channel.empty()) return ParseError(path + ": no Z, Y or R channel");
    d.depth.assign(static_cast<size_t>(d.width) * d.height, 0.0f);
    Imf::FrameBuffer fb;
    char* base = reinterpret_cast<char*>(d.depth.data()) -
                 (static_cast<ptrdiff_t>(dw.min.x) + static_cast<ptrdiff_t>(dw.min.y) * d.width) * static_cast<ptrdiff_t>(sizeof(float));
    fb.insert(channel.c_str(), Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * d.width));
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    return d;
  } catch (const std::exception& e) {
    return ParseError("cannot read '" + path + "' as OpenEXR: " + e.what());
  }
}

}  // namespace omni::formats
