#pragma once
// Cameras through V4L2 (video capture, streaming I/O): per camera several mmap buffers, one poll
// over all of them, GREY / YUYV / MJPEG (stored as mono8: the kernels use grey), exposure and
// gain controls. Each frame's stamp is the driver's CLOCK_MONOTONIC buffer timestamp corrected to
// mid-exposure: start-of-exposure stamps (V4L2_BUF_FLAG_TSTAMP_SRC_SOE) + exposure / 2,
// end-of-frame stamps (the default) - readout - exposure / 2. A driver that stamps with another
// clock gets the dequeue time instead (counted, and said in the camera's description). Frames
// flagged V4L2_BUF_FLAG_ERROR are counted and discarded; `sequence` gaps reach the frame-set
// assembler, which counts them as drops. A camera that disappears (ENODEV) is closed and reported;
// the others go on.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "omni/recorder/sources.h"

struct v4l2_buffer;

namespace omni::recorder {

// record.yaml's `cameras` (with its source).
struct V4L2CameraOptions {
  std::vector<std::string> devices = {"/dev/video0", "/dev/video1", "/dev/video2", "/dev/video3"};  // One per rig camera, in the rig's order.
  int width = 1280, height = 800;                                                                   // Pixels; the driver must accept exactly this.
  std::string format = "GREY";                                                                      // GREY, YUYV or MJPG (fourcc).
  double fps = 20.0;         // Frame interval asked for (VIDIOC_S_PARM; ignored where unsupported).
  int buffers = 6;           // mmap buffers per camera (>= 2).
  double exposure_us = 0.0;  // Manual exposure (> 0), else the camera's setting is kept.
  double gain = -1.0;        // V4L2_CID_GAIN (>= 0), else kept.
  double readout_us = 0.0;   // End-of-frame stamps: exposure end -> stamp (sensor readout).
  template <typename V>
  void VisitFields(V& v) {
    v.Field("devices", &devices, "V4L2 device per rig camera, in the rig's order");
    v.Field("width", &width, "pixels (the driver must offer exactly this)");
    v.Field("height", &height, "pixels");
    v.Field("format", &format, "GREY, YUYV or MJPG (stored as mono8)");
    v.Field("fps", &fps, "frame interval asked of the driver, Hz (triggered sensors follow the trigger)");
    v.Field("buffers", &buffers, "mmap buffers per camera");
    v.Field("exposure_us", &exposure_us, "manual exposure, us (0: keep the camera's setting)");
    v.Field("gain", &gain, "V4L2 gain (-1: keep)");
    v.Field("readout_us", &readout_us, "end-of-frame stamps: exposure end to stamp, us (sensor readout)");
  }
  Status Validate() const;
};

// Frame payload -> mono8 (rows packed; bytesperline may pad the source rows).
Result<formats::CameraImage> ToMono8(uint32_t fourcc, int width, int height, uint32_t bytesperline, const uint8_t* data, size_t bytesused);
// The mid-exposure host time of a dequeued buffer (see the header comment). *clock_ok is false
// when the buffer's clock is not CLOCK_MONOTONIC and dequeue_ns was used.
int64_t MidExposureNs(const v4l2_buffer& buffer, int64_t exposure_ns, int64_t readout_ns, int64_t dequeue_ns, bool* clock_ok);
// "GREY" -> V4L2_PIX_FMT_GREY; 0 for an unknown name.
uint32_t FourccFromName(const std::string& name);
std::string FourccName(uint32_t fourcc);

class V4L2Cameras : public CameraSource {
 public:
  // Opens and configures every device (errors name the device and what it refused).
  static Result<std::unique_ptr<V4L2Cameras>> Open(const V4L2CameraOptions& options);
  ~V4L2Cameras() override;
  int num_cameras() const override { return static_cast<int>(cams_.size()); }
  Status Start() override;
  Status Wait(int timeout_ms, std::vector<CameraFrame>* out) override;
  void Stop() override;
  CameraSourceStats stats() const override { return stats_; }
  std::vector<std::string> Describe() const override;

 private:
  struct Camera;
  explicit V4L2Cameras(const V4L2CameraOptions& o);
  Status Dequeue(int index, std::vector<CameraFrame>* out);
  V4L2CameraOptions o_;
  std::vector<std::unique_ptr<Camera>> cams_;
  CameraSourceStats stats_;
  bool streaming_ = false;
};

// `omni devices`: every /dev/video* capture device with its formats and frame sizes.
struct VideoDeviceInfo {
  std::string path, card, driver, bus;
  bool capture = false;
  std::vector<std::string> formats;  // "GREY 1280x800 640x400", ...
  std::string error;                 // Could not be opened / queried.
};
std::vector<VideoDeviceInfo> ListVideoDevices();

}  // namespace omni::recorder
