#include "omni/recorder/v4l2_camera.h"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <optional>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>

#include "omni/core/logging.h"

namespace omni::recorder {
namespace {

int Xioctl(int fd, unsigned long request, void* arg) {
  int r;
  do {
    r = ioctl(fd, request, arg);
  } while (r == -1 && errno == EINTR);
  return r;
}

std::string Errno() { return std::strerror(errno); }

int64_t ToNs(const timeval& t) { return static_cast<int64_t>(t.tv_sec) * 1'000'000'000 + static_cast<int64_t>(t.tv_usec) * 1000; }

}  // namespace

Status V4L2CameraOptions::Validate() const {
  if (devices.empty()) return InvalidArgumentError("cameras.devices: no V4L2 device given");
  if (width <= 0 || height <= 0) return InvalidArgumentError(fmt::format("cameras: bad size {}x{}", width, height));
  if (FourccFromName(format) == 0) return InvalidArgumentError("cameras.format: '" + format + "' is not GREY, YUYV or MJPG");
  if (buffers < 2 || buffers > 32) return InvalidArgumentError(fmt::format("cameras.buffers: {} (2 to 32)", buffers));
  if (fps <= 0) return InvalidArgumentError("cameras.fps must be > 0");
  if (readout_us < 0) return InvalidArgumentError("cameras.readout_us must be >= 0");
  return Status::Ok();
}

uint32_t FourccFromName(const std::string& name) {
  if (name == "GREY") return V4L2_PIX_FMT_GREY;
  if (name == "YUYV") return V4L2_PIX_FMT_YUYV;
  if (name == "MJPG" || name == "MJPEG") return V4L2_PIX_FMT_MJPEG;
  return 0;
}

std::string FourccName(uint32_t f) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((f >> (8 * i)) & 0xFF);
    s += (c >= 32 && c < 127) ? c : '?';
  }
  return s;
}

Result<formats::CameraImage> ToMono8(uint32_t fourcc, int width, int height, uint32_t bytesperline, const uint8_t* data,
                                     size_t bytesused) {
  formats::CameraImage im;
  im.width = width;
  im.height = height;
  im.encoding = "mono8";
  im.step = static_cast<uint32_t>(width);
  if (width <= 0 || height <= 0) return InvalidArgumentError(fmt::format("frame size {}x{}", width, height));
  if (fourcc == V4L2_PIX_FMT_MJPEG) {
    cv::Mat encoded(1, static_cast<int>(bytesused), CV_8UC1, const_cast<uint8_t*>(data));
    cv::Mat grey = cv::imdecode(encoded, cv::IMREAD_GRAYSCALE);
    if (grey.empty()) return DataLossError(fmt::format("MJPEG frame of {} bytes does not decode", bytesused));
    if (grey.cols != width || grey.rows != height) {
      return DataLossError(fmt::format("MJPEG frame is {}x{}, the stream {}x{}", grey.cols, grey.rows, width, height));
    }
    im.data.assign(grey.data, grey.data + static_cast<size_t>(width) * height);
    return im;
  }
  const uint32_t bpp = fourcc == V4L2_PIX_FMT_GREY ? 1 : fourcc == V4L2_PIX_FMT_YUYV ? 2 : 0;
  if (bpp == 0) return UnimplementedError("pixel format " + FourccName(fourcc) + " is not GREY, YUYV or MJPG");
  const uint32_t row = static_cast<uint32_t>(width) * bpp;
  if (bytesperline == 0) bytesperline = row;
  if (bytesperline < row) return DataLossError(fmt::format("bytesperline {} < {} for width {}", bytesperline, row, width));
  const size_t need = static_cast<size_t>(bytesperline) * (height - 1) + row;
  if (bytesused < need) return DataLossError(fmt::format("frame holds {} bytes, {}x{} {} needs {}", bytesused, width, height, FourccName(fourcc), need));
  im.data.resize(static_cast<size_t>(width) * height);
  for (int y = 0; y < height; ++y) {
    const uint8_t* src = data + static_cast<size_t>(y) * bytesperline;
    uint8_t* dst = im.data.data() + static_cast<size_t>(y) * width;
    if (bpp == 1) {
      std::memcpy(dst, src, width);
    } else {
      for (int x = 0; x < width; ++x) dst[x] = src[2 * x];  // Y0 U Y1 V: luma at even bytes.
    }
  }
  return im;
}

int64_t MidExposureNs(const v4l2_buffer& b, int64_t exposure_ns, int64_t readout_ns, int64_t dequeue_ns, bool* clock_ok) {
  const bool monotonic = (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
  if (clock_ok) *clock_ok = monotonic;
  if (!monotonic) return dequeue_ns - readout_ns - exposure_ns / 2;  // Dequeued just after the frame's end.
  const int64_t t = ToNs(b.timestamp);
  if ((b.flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_SOE) return t + exposure_ns / 2;
  return t - readout_ns - exposure_ns / 2;
}

struct V4L2Cameras::Camera {
  std::string path;
  int fd = -1;
  uint32_t fourcc = 0, bytesperline = 0;
  std::vector<std::pair<void*, size_t>> maps;
  int64_t exposure_ns = 0;
  bool exposure_known = false, clock_warned = false, gone = false;
  std::string card;
  ~Camera() {
    for (auto& m : maps) munmap(m.first, m.second);
    if (fd >= 0) close(fd);
  }
};

namespace {

// Sets a control; false when the device has no such control.
bool SetControl(int fd, uint32_t id, int32_t value) {
  v4l2_control c{};
  c.id = id;
  c.value = value;
  return Xioctl(fd, VIDIOC_S_CTRL, &c) == 0;
}

std::optional<int32_t> GetControl(int fd, uint32_t id) {
  v4l2_control c{};
  c.id = id;
  if (Xioctl(fd, VIDIOC_G_CTRL, &c) != 0) return std::nullopt;
  return c.value;
}

}  // namespace

Result<std::unique_ptr<V4L2Cameras>> V4L2Cameras::Open(const V4L2CameraOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  std::unique_ptr<V4L2Cameras> self(new V4L2Cameras(o));
  const uint32_t fourcc = FourccFromName(o.format);
  for (size_t i = 0; i < o.devices.size(); ++i) {
    auto cam = std::make_unique<Camera>();
    cam->path = o.devices[i];
    const std::string who = fmt::format("camera {} ({})", i, cam->path);
    cam->fd = open(cam->path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (cam->fd < 0) return IoError(fmt::format("{}: cannot open: {}", who, Errno()));
    v4l2_capability cap{};
    if (Xioctl(cam->fd, VIDIOC_QUERYCAP, &cap) != 0) return IoError(fmt::format("{}: not a V4L2 device: {}", who, Errno()));
    const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) return InvalidArgumentError(who + ": not a video capture device (a metadata node?)");
    if (!(caps & V4L2_CAP_STREAMING)) return InvalidArgumentError(who + ": no streaming I/O");
    cam->card = reinterpret_cast<const char*>(cap.card);
    v4l2_format f{};
    f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    f.fmt.pix.width = static_cast<uint32_t>(o.width);
    f.fmt.pix.height = static_cast<uint32_t>(o.height);
    f.fmt.pix.pixelformat = fourcc;
    f.fmt.pix.field = V4L2_FIELD_NONE;
    if (Xioctl(cam->fd, VIDIOC_S_FMT, &f) != 0) return IoError(fmt::format("{}: VIDIOC_S_FMT {}x{} {}: {}", who, o.width, o.height, o.format, Errno()));
    if (f.fmt.pix.width != static_cast<uint32_t>(o.width) || f.fmt.pix.height != static_cast<uint32_t>(o.height) || f.fmt.pix.pixelformat != fourcc) {
      return InvalidArgumentError(fmt::format("{}: asked for {}x{} {}, the driver offers {}x{} {} (see omni devices)", who, o.width, o.height, o.format,
                                              f.fmt.pix.width, f.fmt.pix.height, FourccName(f.fmt.pix.pixelformat)));
    }
    cam->fourcc = fourcc;
    cam->bytesperline = f.fmt.pix.bytesperline;
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Xioctl(cam->fd, VIDIOC_G_PARM, &parm) == 0 && (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME)) {
      parm.parm.capture.timeperframe.numerator = 1000;
      parm.parm.capture.timeperframe.denominator = static_cast<uint32_t>(o.fps * 1000 + 0.5);
      if (Xioctl(cam->fd, VIDIOC_S_PARM, &parm) != 0) LogWarning("{}: frame rate {} Hz refused: {}", who, o.fps, Errno());
    }
    if (o.exposure_us > 0) {
      SetControl(cam->fd, V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL);
      if (!SetControl(cam->fd, V4L2_CID_EXPOSURE_ABSOLUTE, static_cast<int32_t>(o.exposure_us / 100.0 + 0.5))) {
        return IoError(fmt::format("{}: cannot set exposure {} us (V4L2_CID_EXPOSURE_ABSOLUTE): {}", who, o.exposure_us, Errno()));
      }
    }
    if (o.gain >= 0 && !SetControl(cam->fd, V4L2_CID_GAIN, static_cast<int32_t>(o.gain)) &&
        !SetControl(cam->fd, V4L2_CID_ANALOGUE_GAIN, static_cast<int32_t>(o.gain))) {
      return IoError(fmt::format("{}: cannot set gain {}: {}", who, o.gain, Errno()));
    }
    if (std::optional<int32_t> e = GetControl(cam->fd, V4L2_CID_EXPOSURE_ABSOLUTE)) {
      cam->exposure_ns = static_cast<int64_t>(*e) * 100'000, cam->exposure_known = true;
    } else if (o.exposure_us > 0) {
      cam->exposure_ns = static_cast<int64_t>(o.exposure_us * 1000), cam->exposure_known = true;
    }
    v4l2_requestbuffers req{};
    req.count = static_cast<uint32_t>(o.buffers);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (Xioctl(cam->fd, VIDIOC_REQBUFS, &req) != 0) return IoError(fmt::format("{}: VIDIOC_REQBUFS: {}", who, Errno()));
    if (req.count < 2) return IoError(fmt::format("{}: the driver gave {} buffers (need 2)", who, req.count));
    for (uint32_t k = 0; k < req.count; ++k) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      b.index = k;
      if (Xioctl(cam->fd, VIDIOC_QUERYBUF, &b) != 0) return IoError(fmt::format("{}: VIDIOC_QUERYBUF {}: {}", who, k, Errno()));
      void* p = mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, cam->fd, b.m.offset);
      if (p == MAP_FAILED) return IoError(fmt::format("{}: mmap buffer {}: {}", who, k, Errno()));
      cam->maps.emplace_back(p, b.length);
    }
    self->cams_.push_back(std::move(cam));
  }
  self->stats_.frames.assign(self->cams_.size(), 0);
  self->stats_.error_frames.assign(self->cams_.size(), 0);
  return self;
}

V4L2Cameras::V4L2Cameras(const V4L2CameraOptions& o) : o_(o) {}
V4L2Cameras::~V4L2Cameras() { Stop(); }

Status V4L2Cameras::Start() {
  for (size_t i = 0; i < cams_.size(); ++i) {
    Camera& c = *cams_[i];
    for (uint32_t k = 0; k < c.maps.size(); ++k) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      b.index = k;
      if (Xioctl(c.fd, VIDIOC_QBUF, &b) != 0) return IoError(fmt::format("camera {} ({}): VIDIOC_QBUF: {}", i, c.path, Errno()));
    }
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Xioctl(c.fd, VIDIOC_STREAMON, &type) != 0) return IoError(fmt::format("camera {} ({}): VIDIOC_STREAMON: {}", i, c.path, Errno()));
  }
  streaming_ = true;
  return Status::Ok();
}

void V4L2Cameras::Stop() {
  if (!streaming_) return;
  for (auto& c : cams_) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (!c->gone) Xioctl(c->fd, VIDIOC_STREAMOFF, &type);
  }
  streaming_ = false;
}

Status V4L2Cameras::Dequeue(int i, std::vector<CameraFrame>* out) {
  Camera& c = *cams_[i];
  for (;;) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    if (Xioctl(c.fd, VIDIOC_DQBUF, &b) != 0) {
      if (errno == EAGAIN) return Status::Ok();
      if (errno == ENODEV || errno == EIO) {
        c.gone = true;
        LogError("camera {} ({}): {}; recording goes on without it", i, c.path, Errno());
        return Status::Ok();
      }
      return IoError(fmt::format("camera {} ({}): VIDIOC_DQBUF: {}", i, c.path, Errno()));
    }
    const int64_t now = HostNowNs();
    if (b.flags & V4L2_BUF_FLAG_ERROR) {
      ++stats_.error_frames[i];
    } else {
      bool clock_ok = true;
      CameraFrame f;
      f.camera = i;
      f.sequence = b.sequence;
      f.stamp_ns = MidExposureNs(b, c.exposure_ns, static_cast<int64_t>(o_.readout_us * 1000), now, &clock_ok);
      if (!clock_ok && !c.clock_warned) {
        c.clock_warned = true;
        LogWarning("camera {} ({}): the driver's timestamps are not CLOCK_MONOTONIC; using the dequeue time", i, c.path);
      }
      Result<formats::CameraImage> im = ToMono8(c.fourcc, o_.width, o_.height, c.bytesperline, static_cast<const uint8_t*>(c.maps[b.index].first), b.bytesused);
      if (im.ok()) {
        f.image = std::move(*im);
        out->push_back(std::move(f));
        ++stats_.frames[i];
      } else {
        ++stats_.error_frames[i];
        LogWarning("camera {} ({}): frame {} discarded: {}", i, c.path, b.sequence, im.status().message());
      }
    }
    if (Xioctl(c.fd, VIDIOC_QBUF, &b) != 0) return IoError(fmt::format("camera {} ({}): VIDIOC_QBUF: {}", i, c.path, Errno()));
  }
}

Status V4L2Cameras::Wait(int timeout_ms, std::vector<CameraFrame>* out) {
  std::vector<pollfd> fds;
  std::vector<int> index;
  for (size_t i = 0; i < cams_.size(); ++i) {
    if (cams_[i]->gone) continue;
    fds.push_back({cams_[i]->fd, POLLIN, 0});
    index.push_back(static_cast<int>(i));
  }
  if (fds.empty()) return IoError("every camera is gone");
  const int r = poll(fds.data(), fds.size(), timeout_ms);
  if (r < 0) return errno == EINTR ? Status::Ok() : IoError("poll over the cameras: " + Errno());
  for (size_t k = 0; k < fds.size(); ++k) {
    if (fds[k].revents & (POLLERR | POLLHUP | POLLNVAL)) {
      Camera& c = *cams_[index[k]];
      c.gone = true;
      LogError("camera {} ({}): the device reported an error; recording goes on without it", index[k], c.path);
    } else if (fds[k].revents & POLLIN) {
      OMNI_RETURN_IF_ERROR(Dequeue(index[k], out));
    }
  }
  return Status::Ok();
}

std::vector<std::string> V4L2Cameras::Describe() const {
  std::vector<std::string> d;
  for (const auto& c : cams_) {
    d.push_back(fmt::format("{} '{}' {}x{} {} exposure {}", c->path, c->card, o_.width, o_.height, FourccName(c->fourcc),
                            c->exposure_known ? fmt::format("{} us", c->exposure_ns / 1000) : std::string("unknown (stamps not corrected)")));
  }
  return d;
}

std::vector<VideoDeviceInfo> ListVideoDevices() {
  std::vector<std::string> paths;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/dev", ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("video", 0) == 0) paths.push_back(e.path().string());
  }
  std::sort(paths.begin(), paths.end(), [](const std::string& a, const std::string& b) {
    return a.size() != b.size() ? a.size() < b.size() : a < b;
  });
  std::vector<VideoDeviceInfo> out;
  for (const std::string& p : paths) {
    VideoDeviceInfo info;
    info.path = p;
    const int fd = open(p.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
      info.error = Errno();
      out.push_back(info);
      continue;
    }
    v4l2_capability cap{};
    if (Xioctl(fd, VIDIOC_QUERYCAP, &cap) != 0) {
      info.error = "VIDIOC_QUERYCAP: " + Errno();
    } else {
      info.card = reinterpret_cast<const char*>(cap.card);
      info.driver = reinterpret_cast<const char*>(cap.driver);
      info.bus = reinterpret_cast<const char*>(cap.bus_info);
      const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
      info.capture = (caps & V4L2_CAP_VIDEO_CAPTURE) && (caps & V4L2_CAP_STREAMING);
      for (uint32_t k = 0; info.capture; ++k) {
        v4l2_fmtdesc fd_desc{};
        fd_desc.index = k;
        fd_desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        if (Xioctl(fd, VIDIOC_ENUM_FMT, &fd_desc) != 0) break;
        std::string line = FourccName(fd_desc.pixelformat);
        for (uint32_t s = 0;; ++s) {
          v4l2_frmsizeenum fs{};
          fs.index = s;
          fs.pixel_format = fd_desc.pixelformat;
          if (Xioctl(fd, VIDIOC_ENUM_FRAMESIZES, &fs) != 0) break;
          if (fs.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
            line += fmt::format(" {}x{}", fs.discrete.width, fs.discrete.height);
          } else {
            line += fmt::format(" {}x{}..{}x{}", fs.stepwise.min_width, fs.stepwise.min_height, fs.stepwise.max_width, fs.stepwise.max_height);
            break;
          }
        }
        info.formats.push_back(line);
      }
    }
    close(fd);
    out.push_back(info);
  }
  return out;
}

}  // namespace omni::recorder
