#include "stereo/nn/safetensors.h"

#include <algorithm>
#include <cstring>
#include <fstream>
#include <sstream>

#include "stereo/base/atomic_write.h"
#include "stereo/base/error.h"
#include "stereo/base/json.h"

namespace stereo::nn {
namespace {

// Refuse absurd headers before allocating: real checkpoints have headers well below this.
constexpr uint64_t kMaxHeaderBytes = 100u << 20;

bool ParseDType(const std::string& name, DType* dtype) {
  if (name == "F32") *dtype = DType::kF32;
  else if (name == "F64") *dtype = DType::kF64;
  else if (name == "I64") *dtype = DType::kI64;
  else return false;
  return true;
}

json::Value ParseHeader(const std::string& header, const std::string& source) {
  try {
    return json::Parse(header);
  } catch (const json::SyntaxError& e) {
    throw FormatError(source + ": JSON header: " + e.detail() + " at byte " + std::to_string(e.offset()));
  }
}

uint64_t ReadLe64(const char* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(p[i]);
  return v;
}

// One tensor's place in the data section, as the header states it (validated).
struct Entry {
  std::string name;
  DType dtype;
  Shape shape;
  uint64_t begin = 0, end = 0;  // relative to the data section
};

struct Layout {
  std::vector<Entry> entries;  // header order
  Metadata metadata;
};

// The 8-byte length field: the header's length, checked against the bytes that follow it.
uint64_t HeaderLength(const std::string& prefix, uint64_t file_size, const std::string& source) {
  if (file_size < 8 || prefix.size() < 8) {
    throw FormatError(source + ": " + std::to_string(file_size) + " bytes, too short for a safetensors header");
  }
  const uint64_t header_len = ReadLe64(prefix.data());
  if (header_len > file_size - 8 || header_len > kMaxHeaderBytes) {
    throw FormatError(source + ": header length " + std::to_string(header_len) + " exceeds the " +
                      std::to_string(file_size - 8) + " bytes after the length field (truncated or not safetensors)");
  }
  return header_len;
}

// Everything the header says, checked against a data section of `data_size` bytes.
Layout ParseLayout(const std::string& header, uint64_t data_size, const std::string& source) {
  const json::Value root = ParseHeader(header, source);
  if (root.kind != json::Value::Kind::kObject) throw FormatError(source + ": header is not a JSON object");
  Layout layout;
  std::vector<std::pair<uint64_t, uint64_t>> ranges;
  for (const auto& [name, entry] : root.object) {
    if (name == "__metadata__") {
      if (entry.kind != json::Value::Kind::kObject) throw FormatError(source + ": __metadata__ is not an object");
      for (const auto& [k, v] : entry.object) {
        if (v.kind != json::Value::Kind::kString) {
          throw FormatError(source + ": __metadata__ value for \"" + k + "\" is not a string");
        }
        layout.metadata[k] = v.string;
      }
      continue;
    }
    const std::string where = source + ": tensor \"" + name + "\"";
    if (entry.kind != json::Value::Kind::kObject) throw FormatError(where + ": entry is not an object");
    for (const auto& [k, v] : entry.object) {
      if (k != "dtype" && k != "shape" && k != "data_offsets") throw FormatError(where + ": unknown field \"" + k + "\"");
    }
    const json::Value* dtype_v = entry.Find("dtype");
    const json::Value* shape_v = entry.Find("shape");
    const json::Value* off_v = entry.Find("data_offsets");
    if (!dtype_v || dtype_v->kind != json::Value::Kind::kString) throw FormatError(where + ": missing string \"dtype\"");
    DType dtype;
    if (!ParseDType(dtype_v->string, &dtype)) {
      throw FormatError(where + ": unsupported dtype \"" + dtype_v->string + "\" (supported: F32, F64, I64)");
    }
    if (!shape_v || shape_v->kind != json::Value::Kind::kArray) throw FormatError(where + ": missing array \"shape\"");
    if (shape_v->array.size() > static_cast<size_t>(kMaxDims)) {
      throw FormatError(where + ": " + std::to_string(shape_v->array.size()) + " dimensions, at most " +
                        std::to_string(kMaxDims) + " supported");
    }
    Shape shape;
    uint64_t numel = 1;
    for (const json::Value& d : shape_v->array) {
      if (d.kind != json::Value::Kind::kNumber || !d.is_integer || d.integer < 0 || d.integer > (int64_t{1} << 40)) {
        throw FormatError(where + ": shape entries must be non-negative integers");
      }
      shape.push_back(d.integer);
      numel *= static_cast<uint64_t>(d.integer);
      if (numel > (uint64_t{1} << 40)) throw FormatError(where + ": shape " + ShapeString(shape) + " too large");
    }
    if (!off_v || off_v->kind != json::Value::Kind::kArray || off_v->array.size() != 2) {
      throw FormatError(where + ": \"data_offsets\" must be [begin, end]");
    }
    for (const json::Value& o : off_v->array) {
      if (o.kind != json::Value::Kind::kNumber || !o.is_integer || o.integer < 0) {
        throw FormatError(where + ": data_offsets must be non-negative integers");
      }
    }
    const uint64_t begin = static_cast<uint64_t>(off_v->array[0].integer);
    const uint64_t end = static_cast<uint64_t>(off_v->array[1].integer);
    if (begin > end || end > data_size) {
      throw FormatError(where + ": data_offsets [" + std::to_string(begin) + ", " + std::to_string(end) +
                        ") outside the " + std::to_string(data_size) + " data bytes");
    }
    const uint64_t expected = numel * DTypeSize(dtype);
    if (end - begin != expected) {
      throw FormatError(where + ": shape " + ShapeString(shape) + " " + dtype_v->string + " needs " +
                        std::to_string(expected) + " bytes, data_offsets span " + std::to_string(end - begin));
    }
    layout.entries.push_back(Entry{name, dtype, shape, begin, end});
    ranges.push_back({begin, end});
  }
  // Ranges must not overlap (and, per the format, leave no holes).
  std::vector<size_t> order(ranges.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return ranges[a] < ranges[b]; });
  uint64_t covered = 0;
  for (size_t k = 0; k < order.size(); ++k) {
    const auto [b, e] = ranges[order[k]];
    if (b < covered) {
      throw FormatError(source + ": tensor \"" + layout.entries[order[k]].name + "\" data [" + std::to_string(b) + ", " +
                        std::to_string(e) + ") overlaps tensor \"" + layout.entries[order[k - 1]].name + "\"");
    }
    if (b > covered) {
      throw FormatError(source + ": " + std::to_string(b - covered) + " unused data bytes before tensor \"" +
                        layout.entries[order[k]].name + "\"");
    }
    covered = e;
  }
  if (covered != data_size) {
    throw FormatError(source + ": " + std::to_string(data_size - covered) + " trailing data bytes not owned by any tensor");
  }
  return layout;
}

}  // namespace

SafetensorsContent ParseSafetensors(const std::string& bytes, const std::string& source) {
  const uint64_t header_len = HeaderLength(bytes, bytes.size(), source);
  const uint64_t data_start = 8 + header_len;
  Layout layout = ParseLayout(bytes.substr(8, header_len), bytes.size() - data_start, source);
  SafetensorsContent content;
  content.metadata = std::move(layout.metadata);
  for (const Entry& e : layout.entries) {
    Tensor t = Tensor::Empty(e.shape, e.dtype);
    if (e.end > e.begin) std::memcpy(t.raw(), bytes.data() + data_start + e.begin, e.end - e.begin);
    content.tensors[e.name] = t;
  }
  return content;
}

SafetensorsIndex ReadSafetensorsIndex(const std::string& path) {
  const std::string source = "'" + path + "'";
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw IoError("cannot open " + source + " for reading");
  const uint64_t file_size = static_cast<uint64_t>(in.tellg());
  in.seekg(0);
  std::string prefix(8, '\0');
  in.read(prefix.data(), 8);
  prefix.resize(static_cast<size_t>(in.gcount()));
  const uint64_t header_len = HeaderLength(prefix, file_size, source);
  std::string header(header_len, '\0');
  in.read(header.data(), static_cast<std::streamsize>(header_len));
  if (static_cast<uint64_t>(in.gcount()) != header_len) throw IoError("cannot read " + source);
  const Layout layout = ParseLayout(header, file_size - 8 - header_len, source);
  SafetensorsIndex index;
  index.metadata = layout.metadata;
  for (const Entry& e : layout.entries) index.tensors[e.name] = {e.dtype, e.shape};
  return index;
}

SafetensorsContent ReadSafetensors(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot open '" + path + "' for reading");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw IoError("cannot read '" + path + "'");
  return ParseSafetensors(buffer.str(), "'" + path + "'");
}

std::string SerializeSafetensors(const TensorMap& tensors, const Metadata& metadata) {
  std::string header = "{";
  bool first = true;
  if (!metadata.empty()) {
    header += "\"__metadata__\":{";
    bool first_meta = true;
    for (const auto& [k, v] : metadata) {
      if (!first_meta) header += ",";
      first_meta = false;
      header += json::Quote(k) + ":" + json::Quote(v);
    }
    header += "}";
    first = false;
  }
  uint64_t offset = 0;
  for (const auto& [name, t] : tensors) {
    if (!t.defined()) throw InvalidArgument("WriteSafetensors: tensor \"" + name + "\" is undefined");
    if (name == "__metadata__") throw InvalidArgument("WriteSafetensors: \"__metadata__\" is reserved");
    if (!first) header += ",";
    first = false;
    std::string shape = "[";
    for (size_t i = 0; i < t.shape().size(); ++i) shape += (i ? "," : "") + std::to_string(t.shape()[i]);
    shape += "]";
    header += json::Quote(name) + ":{\"dtype\":\"" + DTypeName(t.dtype()) + "\",\"shape\":" + shape +
              ",\"data_offsets\":[" + std::to_string(offset) + "," + std::to_string(offset + t.nbytes()) + "]}";
    offset += t.nbytes();
  }
  header += "}";
  while ((8 + header.size()) % 8 != 0) header += ' ';
  std::string out(8, '\0');
  uint64_t len = header.size();
  for (int i = 0; i < 8; ++i) out[i] = static_cast<char>((len >> (8 * i)) & 0xFF);
  out += header;
  out.reserve(out.size() + offset);
  for (const auto& [name, t] : tensors) out.append(static_cast<const char*>(t.raw()), t.nbytes());
  return out;
}

void WriteSafetensors(const std::string& path, const TensorMap& tensors, const Metadata& metadata) {
  io::WriteFileAtomic(path, SerializeSafetensors(tensors, metadata));
}

}  // namespace stereo::nn
