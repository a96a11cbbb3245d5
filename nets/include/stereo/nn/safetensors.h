// safetensors read/write: 8-byte little-endian header length N, N bytes of JSON
// {name: {"dtype": "F32", "shape": [..], "data_offsets": [begin, end]}, "__metadata__": {..}},
// then the raw little-endian data (offsets relative to its start).
//
// Everything is validated: the header length against the file size, the JSON syntax (strict
// parser), each entry's fields, dtype (F32, F64, I64), shape product * dtype size == byte range,
// offsets inside the data, non-overlapping and covering it. Violations throw stereo::FormatError
// naming the file and the tensor; unreadable files throw stereo::IoError.
#pragma once

#include <map>
#include <string>

#include "stereo/nn/tensor.h"

namespace stereo::nn {

using TensorMap = std::map<std::string, Tensor>;
using Metadata = std::map<std::string, std::string>;

struct SafetensorsContent {
  TensorMap tensors;
  Metadata metadata;  // "__metadata__" (string values only)
};

SafetensorsContent ReadSafetensors(const std::string& path);
// What a file holds, with every check ReadSafetensors makes, reading only the length field and
// the header (so a wrong --weights fails before any work, at the cost of one small read).
struct TensorInfo {
  DType dtype = DType::kF32;
  Shape shape;
};
struct SafetensorsIndex {
  std::map<std::string, TensorInfo> tensors;
  Metadata metadata;
};
SafetensorsIndex ReadSafetensorsIndex(const std::string& path);
// Parses an in-memory file; `source` names it in error messages.
SafetensorsContent ParseSafetensors(const std::string& bytes, const std::string& source);

// Writes atomically (stereo::io::AtomicWrite). Tensors are stored in name order; the header is
// padded with spaces to a multiple of 8 bytes so the data is aligned.
void WriteSafetensors(const std::string& path, const TensorMap& tensors, const Metadata& metadata = {});
std::string SerializeSafetensors(const TensorMap& tensors, const Metadata& metadata = {});

}  // namespace stereo::nn
