#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/nn/safetensors.h"

namespace stereo::nn {
namespace {

std::string WithHeader(const std::string& json, const std::string& data) {
  std::string out(8, '\0');
  const uint64_t n = json.size();
  for (int i = 0; i < 8; ++i) out[i] = static_cast<char>((n >> (8 * i)) & 0xFF);
  return out + json + data;
}

std::string ErrorOf(const std::string& bytes) {
  try {
    ParseSafetensors(bytes, "t.safetensors");
  } catch (const FormatError& e) {
    return e.what();
  }
  return "";
}

TEST(Safetensors, RoundTripAllDtypesAndMetadata) {
  TensorMap m;
  m["a.weight"] = Tensor::FromVector(std::vector<float>{1.5f, -2.f, 3.f, 4.f, 5.f, 6.f}, {2, 3});
  m["b"] = Tensor::FromVector(std::vector<double>{0.25, 1e-300}, {2});
  m["bn.num_batches_tracked"] = Tensor::FromVector(std::vector<int64_t>{123456789012}, {});
  m["empty"] = Tensor::Zeros({0, 4});
  const std::string path = ::testing::TempDir() + "/nn_roundtrip.safetensors";
  WriteSafetensors(path, m, {{"format", "pt"}, {"quote\"d", "line\nbreak"}});
  const SafetensorsContent c = ReadSafetensors(path);
  ASSERT_EQ(c.tensors.size(), 4u);
  EXPECT_EQ(c.tensors.at("a.weight").shape(), (Shape{2, 3}));
  EXPECT_EQ(c.tensors.at("a.weight").ToDoubleVector()[0], 1.5);
  EXPECT_EQ(c.tensors.at("b").Get(1), 1e-300);
  EXPECT_EQ(c.tensors.at("bn.num_batches_tracked").dtype(), DType::kI64);
  EXPECT_EQ(c.tensors.at("bn.num_batches_tracked").data<int64_t>()[0], 123456789012);
  EXPECT_EQ(c.tensors.at("empty").numel(), 0);
  EXPECT_EQ(c.metadata.at("format"), "pt");
  EXPECT_EQ(c.metadata.at("quote\"d"), "line\nbreak");
  // Header padded so the data starts 8-byte aligned.
  const std::string bytes = SerializeSafetensors(m);
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | static_cast<unsigned char>(bytes[i]);
  EXPECT_EQ((8 + n) % 8, 0u);
  std::remove(path.c_str());
}

TEST(Safetensors, ParsesHandWrittenFile) {
  std::string data(8, '\0');
  const float v[2] = {1.0f, -0.5f};
  std::memcpy(&data[0], v, 8);
  const auto c = ParseSafetensors(
      WithHeader(R"( {"__metadata__": {"k": "v\u00e9"}, "x": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]}} )", data),
      "hand");
  EXPECT_EQ(c.tensors.at("x").Get(1), -0.5);
  EXPECT_EQ(c.metadata.at("k"), "v\xc3\xa9");
}

TEST(Safetensors, RejectsCorruptFilesWithClearMessages) {
  const std::string ok_entry = R"("x": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]})";
  const std::string data(8, '\0');
  EXPECT_NE(ErrorOf("abc").find("too short"), std::string::npos);
  // Header length beyond the file (truncation).
  std::string truncated = WithHeader("{" + ok_entry + "}", data);
  truncated.resize(20);
  EXPECT_NE(ErrorOf(truncated).find("header length"), std::string::npos);
  // Data truncated: offsets outside.
  std::string short_data = WithHeader("{" + ok_entry + "}", data.substr(0, 4));
  EXPECT_NE(ErrorOf(short_data).find("outside"), std::string::npos);
  // Malformed JSON variants.
  EXPECT_NE(ErrorOf(WithHeader("{" + ok_entry + ",}", data)).find("JSON header"), std::string::npos);
  EXPECT_NE(ErrorOf(WithHeader("{" + ok_entry + "} x", data)).find("trailing"), std::string::npos);
  EXPECT_NE(ErrorOf(WithHeader("{" + ok_entry + ", " + ok_entry + "}", data)).find("duplicate key"), std::string::npos);
  EXPECT_NE(ErrorOf(WithHeader(R"({"x": {"dtype": "F32", "shape": [02], "data_offsets": [0, 8]}})", data)).find("leading zero"),
            std::string::npos);
  EXPECT_NE(ErrorOf(WithHeader("{\"x\": \"a\tb\"}", data)).find("control character"), std::string::npos);
  // Semantics.
  EXPECT_NE(ErrorOf(WithHeader(R"({"x": {"dtype": "F16", "shape": [4], "data_offsets": [0, 8]}})", data)).find("unsupported dtype \"F16\""),
            std::string::npos);
  EXPECT_NE(ErrorOf(WithHeader(R"({"x": {"dtype": "F32", "shape": [3], "data_offsets": [0, 8]}})", data)).find("needs 12 bytes"),
            std::string::npos);
  EXPECT_NE(ErrorOf(WithHeader(R"({"x": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]}, "y": {"dtype": "F32", "shape": [1], "data_offsets": [4, 8]}})",
                               data)).find("overlaps"),
            std::string::npos);
  EXPECT_NE(ErrorOf(WithHeader(R"({"x": {"dtype": "F32", "shape": [1], "data_offsets": [0, 4]}})", data)).find("trailing data"),
            std::string::npos);
  EXPECT_NE(ErrorOf(WithHeader(R"({"x": {"dtype": "F32", "shape": [2]}})", data)).find("data_offsets"), std::string::npos);
  EXPECT_NE(ErrorOf(WithHeader(R"([1, 2])", data)).find("not a JSON object"), std::string::npos);
  EXPECT_THROW(ReadSafetensors("/nonexistent/x.safetensors"), IoError);
}

TEST(Safetensors, FuzzedBytesNeverCrash) {
  TensorMap m;
  m["w"] = Tensor::FromVector(std::vector<float>{1, 2, 3}, {3});
  m["n"] = Tensor::FromVector(std::vector<int64_t>{7}, {1});
  const std::string good = SerializeSafetensors(m, {{"a", "b"}});
  Rng rng(9);
  int rejected = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::string bytes = good;
    const int flips = 1 + static_cast<int>(rng.NextU64() % 3);
    for (int f = 0; f < flips; ++f) bytes[rng.NextU64() % bytes.size()] = static_cast<char>(rng.NextU64());
    if (rng.NextU64() % 4 == 0) bytes.resize(rng.NextU64() % bytes.size());
    try {
      ParseSafetensors(bytes, "fuzz");
    } catch (const FormatError&) {
      ++rejected;
    }
  }
  EXPECT_GT(rejected, 100);  // most corruptions are detected; none crashed
}

// Every key, shape and dtype of the official LaC checkpoint (DataParallel "module." prefix) fits
// the format and the tensor type: zero tensors of those shapes survive a round trip.
TEST(Safetensors, HoldsTheFullLacCheckpointLayout) {
  const std::string path = std::string(STEREO_SHARED_DATA_DIR) + "/../lac_state_dict_keys.txt";
  std::ifstream in(path);
  if (!in) GTEST_SKIP() << "no " << path;
  TensorMap m;
  int64_t parameters = 0;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    std::string key, shape_text, dtype, kind;
    std::getline(fields, key, '\t');
    std::getline(fields, shape_text, '\t');
    std::getline(fields, dtype, '\t');
    std::getline(fields, kind, '\t');
    Shape shape;
    std::string digits;
    for (char ch : shape_text) {
      if (ch >= '0' && ch <= '9') {
        digits += ch;
      } else if (!digits.empty()) {
        shape.push_back(std::stoll(digits));
        digits.clear();
      }
    }
    ASSERT_TRUE(dtype == "float32" || dtype == "int64") << key;
    m["module." + key] = Tensor::Zeros(shape, dtype == "int64" ? DType::kI64 : DType::kF32);
    if (kind == "P") parameters += ShapeNumel(shape);
  }
  EXPECT_EQ(m.size(), 761u);
  EXPECT_EQ(parameters, 9429798);
  const SafetensorsContent c = ParseSafetensors(SerializeSafetensors(m), "lac");
  ASSERT_EQ(c.tensors.size(), m.size());
  for (const auto& [k, t] : m) {
    EXPECT_EQ(c.tensors.at(k).shape(), t.shape()) << k;
    EXPECT_EQ(c.tensors.at(k).dtype(), t.dtype()) << k;
  }
}

}  // namespace
}  // namespace stereo::nn
