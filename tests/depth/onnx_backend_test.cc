// The ONNX disparity backend with small models that the test writes itself (ONNX is protobuf; the
// few messages needed are encoded here by hand): input [1,2,H,W] grey 0..1, output [1,H,W,1].
// The model computes disparity = a * left + b * right (a 1x1 convolution) and transposes NCHW to
// NHWC, so the test can check the channel order, the layout, the 0..1 scaling and the rescaling of
// disparity when the network's input size differs from the images.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>

#include "omni/depth/disparity.h"
#include "test_data.h"

namespace omni::depth {
namespace {

// Protobuf wire format: varints, and length-delimited fields.
class Proto {
 public:
  Proto& Varint(int field, uint64_t v) {
    Key(field, 0);
    Raw(v);
    return *this;
  }
  Proto& Bytes(int field, const std::string& s) {
    Key(field, 2);
    Raw(s.size());
    out_ += s;
    return *this;
  }
  Proto& Message(int field, const Proto& m) { return Bytes(field, m.out_); }
  Proto& PackedFloats(int field, const std::vector<float>& f) {
    std::string s(f.size() * 4, '\0');
    std::memcpy(s.data(), f.data(), s.size());
    return Bytes(field, s);
  }
  const std::string& str() const { return out_; }

 private:
  void Key(int field, int wire) { Raw(static_cast<uint64_t>(field) << 3 | wire); }
  void Raw(uint64_t v) {
    while (v >= 0x80) out_ += static_cast<char>((v & 0x7F) | 0x80), v >>= 7;
    out_ += static_cast<char>(v);
  }
  std::string out_;
};

Proto TensorType(const std::vector<int64_t>& dims) {  // TypeProto { tensor_type { elem_type FLOAT, shape } }
  Proto shape;
  for (int64_t d : dims) shape.Message(1, Proto().Varint(1, static_cast<uint64_t>(d)));
  return Proto().Message(1, Proto().Varint(1, 1).Message(2, shape));
}

std::string WriteModel(const std::string& path, int H, int W, float a, float b) {
  Proto weights;  // TensorProto: dims [1,2,1,1], FLOAT, name, float_data.
  for (int64_t d : {1, 2, 1, 1}) weights.Varint(1, static_cast<uint64_t>(d));
  weights.Varint(2, 1).PackedFloats(4, {a, b}).Bytes(8, "w");
  Proto kernel = Proto().Bytes(1, "kernel_shape").Varint(20, 7).Varint(8, 1).Varint(8, 1);
  Proto conv = Proto().Bytes(1, "input").Bytes(1, "w").Bytes(2, "nchw").Bytes(3, "conv").Bytes(4, "Conv").Message(5, kernel);
  Proto perm = Proto().Bytes(1, "perm").Varint(20, 7);  // AttributeProto INTS.
  for (int64_t p : {0, 2, 3, 1}) perm.Varint(8, static_cast<uint64_t>(p));
  Proto transpose = Proto().Bytes(1, "nchw").Bytes(2, "disparity").Bytes(3, "nhwc").Bytes(4, "Transpose").Message(5, perm);
  Proto graph;
  graph.Message(1, conv).Message(1, transpose).Bytes(2, "test_stereo").Message(5, weights);
  graph.Message(11, Proto().Bytes(1, "input").Message(2, TensorType({1, 2, H, W})));
  graph.Message(12, Proto().Bytes(1, "disparity").Message(2, TensorType({1, H, W, 1})));
  Proto model;
  model.Varint(1, 7).Bytes(2, "omnikit-test").Message(7, graph).Message(8, Proto().Bytes(1, "").Varint(2, 11));
  std::ofstream(path, std::ios::binary) << model.str();
  return path;
}

TEST(OnnxBackend, LayoutChannelOrderAndScaling) {
  const std::string dir = testing::MakeTempDir();
  const int W = 64, H = 48;
  OnnxOptions o;
  o.model = WriteModel(dir + "/m.onnx", H, W, 40.0f, -8.0f);
  o.speckle_window = 0;
  Result<std::unique_ptr<DisparityBackend>> b = CreateOnnxBackend(o);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  cv::Mat left(H, W, CV_8UC1), right(H, W, CV_8UC1);
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) left.at<uint8_t>(v, u) = static_cast<uint8_t>(100 + u + v), right.at<uint8_t>(v, u) = static_cast<uint8_t>(3 * v);
  }
  Result<cv::Mat> d = (*b)->Compute(left, right);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  ASSERT_EQ(d->rows, H);
  ASSERT_EQ(d->cols, W);
  double worst = 0;
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const double expected = 40.0 * (100 + u + v) / 255.0 - 8.0 * (3 * v) / 255.0;
      worst = std::max(worst, std::abs(d->at<float>(v, u) - expected));
    }
  }
  EXPECT_LT(worst, 1e-4);
}

TEST(OnnxBackend, DisparityIsRescaledFromTheNetworkWidth) {
  const std::string dir = testing::MakeTempDir();
  OnnxOptions o;
  o.model = WriteModel(dir + "/half.onnx", 24, 32, 20.0f, 0.0f);
  o.input_width = 32;
  o.input_height = 24;
  Result<std::unique_ptr<DisparityBackend>> b = CreateOnnxBackend(o);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  const cv::Mat left(48, 64, CV_8UC1, cv::Scalar(204)), right(48, 64, CV_8UC1, cv::Scalar(0));
  Result<cv::Mat> d = (*b)->Compute(left, right);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  // 20 * 0.8 = 16 px at the network's 32 px width is 32 px at the images' 64 px.
  for (int v = 0; v < 48; v += 7) {
    for (int u = 0; u < 64; u += 9) EXPECT_NEAR(d->at<float>(v, u), 32.0f, 1e-3) << u << "," << v;
  }
}

TEST(OnnxBackend, ClearErrors) {
  OnnxOptions o;
  EXPECT_FALSE(CreateOnnxBackend(o).ok());  // No model.
  o.model = "/nonexistent/model.onnx";
  Result<std::unique_ptr<DisparityBackend>> r = CreateOnnxBackend(o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("/nonexistent/model.onnx"), std::string::npos);
  const std::string dir = testing::MakeTempDir();
  std::ofstream(dir + "/junk.onnx") << "not a protobuf";
  o.model = dir + "/junk.onnx";
  EXPECT_FALSE(CreateOnnxBackend(o).ok());
  o.target = "tpu";
  EXPECT_FALSE(CreateOnnxBackend(o).ok());
}

}  // namespace
}  // namespace omni::depth
