// The structural check of a level-5 MAT file (MAT-File Format, "Data
// Element Format"), made before matio reads it: matio trusts the file's
// byte counts and dimensions to allocate and to read.
#include "ipwalk/detail/mat_elements.hpp"

#include <array>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <optional>
#include <string>

#include <zlib.h>

#include "ipwalk/model.hpp"

namespace ipwalk::detail {
namespace {

/// A level-5 MAT file is a 128-byte header and a sequence of tagged
/// elements (8-byte tag: type, byte count). Every element must lie inside
/// the file, and every subelement of an array inside the array: matio reads
/// past the end of a truncated one and returns whatever memory held, and
/// trusts a byte count to allocate (MAT-File Format, "Data Element Format").
/// A compressed element (miCOMPRESSED, top level only) is inflated and its
/// content checked the same way.
constexpr std::uint32_t kMiMatrix = 14, kMiCompressed = 15, kMiInt32 = 5, kObjectClass = 3, kSparseClass = 5;

/// More arrays than this in one file (structs' fields and cells' contents
/// included) are refused: matio allocates a variable of about 200 bytes for
/// each, so a 23 kB compressed file of 2 x 10^6 empty fields took 8 s and
/// 440 MB (over 2 GB under ASan). A table and its metadata are a few dozen.
constexpr std::size_t kMaxArrays = 100000;

/// More numeric or char values than this in one file are refused: matio
/// converts each to its class's type (an int8-stored double takes 8 bytes
/// for 1), twice for a complex array. A table of 10^6 rows holds 3 x 10^6.
constexpr std::size_t kMaxValues = std::size_t{1} << 25;

/// Inflated content beyond this is refused (a table of 10^6 rows and a
/// few targets is under 100 MiB).
constexpr std::size_t kMaxInflatedBytes = std::size_t{256} << 20;

/// The 32-bit words of a file's bytes, in the file's byte order.
struct Words {
  const std::string& bytes;
  bool swap = false;
  std::uint32_t operator()(std::size_t at) const {
    std::uint32_t v = 0;
    std::memcpy(&v, bytes.data() + at, 4);
    return swap ? __builtin_bswap32(v) : v;
  }
};

/// The `index`-th subelement of the array at byte `at` ({type, bytes,
/// offset of its data}), or type 0 if the array ends first.
struct Subelement {
  std::uint32_t type = 0;
  std::size_t bytes = 0, data = 0;
};
Subelement subelement(std::size_t at, std::size_t size, int index, const Words& word) {
  std::size_t sub = at + 8;
  for (int i = 0; i < index && sub + 8 <= at + 8 + size; ++i) {
    const std::uint32_t tag = word(sub);
    sub += (tag >> 16) != 0 ? 8 : (8 + std::size_t{word(sub + 4)} + 7) / 8 * 8;
  }
  if (sub + 8 > at + 8 + size) return {};
  const std::uint32_t tag = word(sub);
  if ((tag >> 16) != 0) return {tag & 0xFFFF, tag >> 16, sub + 4};  // small element
  return {tag, word(sub + 4), sub + 8};
}

/// `v` as four hexadecimal digits.
std::string hex4(std::uint32_t v) {
  char text[16];
  std::snprintf(text, sizeof text, "%04x", v & 0xFFFFu);
  return text;
}

/// The name of an array class ipwalk does not read.
const char* unread_class_name(std::uint32_t array_class) {
  switch (array_class) {
    case kObjectClass: return "object";
    case kSparseClass: return "sparse";
    case 16: return "function handle";
    case 17: return "opaque";
    default: return "no such class";
  }
}

/// An uncompressed array (element at byte `at`, `size` bytes): flags, then
/// its dimensions. matio allocates (and for structs clears) one slot per
/// element before reading any: every element takes at least a byte of the
/// file, so more elements than bytes is a damaged file, refused before
/// matio spends minutes and gigabytes on it.
std::optional<std::size_t> check_array_dims(const std::string& path, std::size_t at, std::size_t size, const Words& word) {
  if (size == 0) return std::nullopt;  // an empty array: nothing to allocate
  // matio takes the flags and dimensions from where they belong, whatever
  // their tags say: an array without its 8-byte miUINT32 flags is damaged.
  if (size < 24 || word(at + 8) != 6 || word(at + 12) != 8) {
    throw InputError(path + ": damaged MATLAB file (the array at byte " + std::to_string(at) +
                     " does not start with its array flags)");
  }
  const std::uint32_t array_class = word(at + 16) & 0xFF;
  // A table and its metadata are numeric, char, cell and struct arrays.
  // matio's readers of the other classes (sparse, object, function handle,
  // opaque) trust counts this check does not know: refused, not left to it.
  if (array_class == 0 || array_class == kObjectClass || array_class == kSparseClass || array_class > 15) {
    throw InputError(path + ": the array at byte " + std::to_string(at) + " is of MATLAB class " +
                     std::to_string(array_class) + " (" + unread_class_name(array_class) +
                     "); ipwalk reads numeric, logical, char, cell and struct arrays only");
  }
  const Subelement dims = subelement(at, size, 1, word);
  // matio reads the dimensions as miINT32 whatever their tag says.
  if (dims.type != kMiInt32) {
    throw InputError(path + ": damaged MATLAB file (the array at byte " + std::to_string(at) +
                     " has dimensions of data type " + std::to_string(dims.type) + ", not miINT32)");
  }
  if (dims.bytes > size) return std::nullopt;
  std::size_t count = 1;
  for (std::size_t d = 0; d + 4 <= dims.bytes && dims.data + d + 4 <= at + 8 + size; d += 4) {
    const std::uint32_t n = word(dims.data + d);
    if (n != 0 && count > size / n) {
      throw InputError(path + ": damaged MATLAB file (the array at byte " + std::to_string(at) +
                       " claims more elements than its " + std::to_string(size) + " bytes can hold)");
    }
    count *= n;
  }
  return count;
}

/// Bytes per value of a numeric data type (0: not numeric).
std::size_t value_bytes(std::uint32_t type) {
  switch (type) {
    case 1: case 2: return 1;          // miINT8, miUINT8
    case 3: case 4: return 2;          // miINT16, miUINT16
    case 5: case 6: case 7: return 4;  // miINT32, miUINT32, miSINGLE
    case 9: case 12: case 13: return 8;  // miDOUBLE, miINT64, miUINT64
    default: return 0;
  }
}

/// A numeric array's real part (its fourth subelement) holds at least as
/// many values as its dimensions say: matio reads by the dimensions, on
/// into whatever follows (the next field, or past the end of the file).
void check_numeric_data(const std::string& path, std::size_t at, std::size_t size, std::size_t count, const Words& word) {
  const std::uint32_t array_class = word(at + 16) & 0xFF;
  if (array_class < 6 || array_class > 15 || count == 0) return;  // mxDOUBLE_CLASS .. mxUINT64_CLASS
  const Subelement real = subelement(at, size, 3, word);
  const std::size_t each = value_bytes(real.type);
  if (each == 0 || real.bytes / each < count) {
    throw InputError(path + ": damaged MATLAB file (the array at byte " + std::to_string(at) + " has " +
                     std::to_string(count) + " elements but its data holds " +
                     std::to_string(each ? real.bytes / each : 0) + ")");
  }
}

/// A cell array or struct: matio allocates and clears one pointer per
/// element and field before reading any, and each takes an element of at
/// least an 8-byte tag in the file, so more slots than size / 8 is a damaged
/// file (a 40 kB struct of 30,000 x 30,000 would claim 7 GB). matio also
/// allocates a variable per slot: `slots` counts them over the file, up to
/// kMaxArrays.
void check_container_slots(const std::string& path, std::size_t at, std::size_t size, std::size_t count,
                           const Words& word, std::size_t& slots) {
  const std::uint32_t array_class = word(at + 16) & 0xFF;
  if ((array_class != 1 && array_class != 2) || count == 0) return;  // mxCELL_CLASS, mxSTRUCT_CLASS
  std::size_t fields = 1;
  if (array_class == 2) {  // after the name: the field-name length, then the names
    const Subelement length = subelement(at, size, 3, word), names = subelement(at, size, 4, word);
    const std::uint32_t name_bytes = length.type == kMiInt32 && length.bytes == 4 ? word(length.data) : 0;
    if (name_bytes == 0 || names.type == 0) return;  // matio decides
    fields = names.bytes / name_bytes;
  }
  if (fields != 0 && count > size / 8 / fields) {
    throw InputError(path + ": damaged MATLAB file (the " + (array_class == 2 ? "struct" : "cell array") +
                     " at byte " + std::to_string(at) + " claims " + std::to_string(count) + " x " +
                     std::to_string(fields) + " values, more than its " + std::to_string(size) + " bytes can hold)");
  }
  slots += count * fields;  // count * fields <= size / 8: no overflow
  if (slots > kMaxArrays) {
    throw InputError(path + ": the file's structs and cell arrays hold more than " + std::to_string(kMaxArrays) +
                     " values in all; a controller table needs a few dozen");
  }
}

/// The zlib stream in bytes [at, at + size) of `bytes`, inflated; refused if
/// it is damaged, cut short or inflates beyond kMaxInflatedBytes.
std::string inflate_element(const std::string& where, const std::string& bytes, std::size_t at, std::size_t size) {
  z_stream zs{};
  if (inflateInit(&zs) != Z_OK) throw InputError(where + ": cannot start zlib");
  std::string out;
  std::array<char, 1 << 16> chunk{};
  zs.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data() + at));
  zs.avail_in = static_cast<uInt>(size);
  int status = Z_OK;
  while (status == Z_OK) {
    zs.next_out = reinterpret_cast<Bytef*>(chunk.data());
    zs.avail_out = static_cast<uInt>(chunk.size());
    status = inflate(&zs, Z_NO_FLUSH);
    out.append(chunk.data(), chunk.size() - zs.avail_out);
    if (out.size() > kMaxInflatedBytes) status = Z_MEM_ERROR;
    if (status == Z_BUF_ERROR && zs.avail_in == 0) break;  // the stream stops before its end
  }
  inflateEnd(&zs);
  const std::string element = "the compressed element at byte " + std::to_string(at - 8);
  if (out.size() > kMaxInflatedBytes) {
    throw InputError(where + ": " + element + " inflates to more than " + std::to_string(kMaxInflatedBytes >> 20) + " MiB");
  }
  if (status != Z_STREAM_END) {
    throw InputError(where + ": damaged MATLAB file (" + element + " is " +
                     (status == Z_BUF_ERROR ? "cut short" : "not a valid zlib stream") + ")");
  }
  return out;
}

/// Every element in [at, end) lies inside it, and so, recursively, does every
/// subelement of an array (8-byte aligned; a small element is one 8-byte tag).
struct Budget {
  std::size_t arrays = 0, slots = 0;  ///< counted so far, each up to kMaxArrays
  std::size_t values = 0;             ///< numeric and char values so far, up to kMaxValues
};

/// Adds an array's values to the budget (numeric and char arrays; a complex
/// one counts twice).
void count_values(const std::string& path, std::size_t at, std::size_t count, const Words& word, Budget& budget) {
  const std::uint32_t flags = word(at + 16), array_class = flags & 0xFF;
  if (array_class != 4 && (array_class < 6 || array_class > 15)) return;  // mxCHAR_CLASS, numeric
  budget.values += (flags & 0x800u) != 0 ? 2 * count : count;             // count <= size: no overflow
  if (budget.values > kMaxValues) {
    throw InputError(path + ": the file's arrays hold more than " + std::to_string(kMaxValues) +
                     " numbers and characters in all; a table of 10^6 rows holds 3 x 10^6");
  }
}

void check_elements(const std::string& path, std::size_t at, std::size_t end, bool nested, int depth, const Words& word,
                    Budget& budget) {
  if (depth > 32) throw InputError(path + ": damaged MATLAB file (arrays nested more than 32 deep)");
  while (at < end) {
    if (end - at < 8) throw InputError(path + ": truncated MATLAB file (a partial element tag at byte " + std::to_string(at) + ")");
    const std::uint32_t type = word(at);
    if ((type >> 16) != 0) {  // small element: its data inside the tag
      at += 8;
      continue;
    }
    const std::size_t size = word(at + 4);
    if (size > end - at - 8) {
      throw InputError(path + ": truncated MATLAB file (the element at byte " + std::to_string(at) + " needs " +
                       std::to_string(size + 8) + " bytes, " + std::to_string(end - at) + " are left)");
    }
    if (type == kMiCompressed && depth == 0) {  // a top-level element of the file
      const std::string content = inflate_element(path, word.bytes, at + 8, size);
      check_elements(path + " (inflated element at byte " + std::to_string(at) + ")", 0, content.size(), false, depth + 1,
                     Words{content, word.swap}, budget);
    } else if (type == kMiCompressed) {
      throw InputError(path + ": damaged MATLAB file (a compressed element inside another at byte " + std::to_string(at) + ")");
    }
    if (type == kMiMatrix) {
      if (++budget.arrays > kMaxArrays) {
        throw InputError(path + ": the file holds more than " + std::to_string(kMaxArrays) +
                         " arrays (struct fields and cell contents included); a controller table needs a few dozen");
      }
      const std::optional<std::size_t> count = check_array_dims(path, at, size, word);
      check_elements(path, at + 8, at + 8 + size, true, depth + 1, word, budget);
      if (count) {
        check_numeric_data(path, at, size, *count, word);
        check_container_slots(path, at, size, *count, word, budget.slots);
        count_values(path, at, *count, word, budget);
      }
    }
    at += nested ? (8 + size + 7) / 8 * 8 : 8 + size;
  }
}


}  // namespace

void check_mat_elements(const std::string& path, const std::string& bytes) {
  if (bytes.size() < 128) throw InputError(path + ": not a MATLAB file (" + std::to_string(bytes.size()) + " bytes)");
  const bool swap = bytes[126] == 'M' && bytes[127] == 'I';
  // Level 4 files cannot hold a struct (and matio allocates whatever their
  // 20-byte header claims): only level 5 headers are read.
  if (!swap && !(bytes[126] == 'I' && bytes[127] == 'M')) {
    throw InputError(path + ": not a MATLAB level 5 or 7.3 file (the struct C needs one)");
  }
  const Words word{bytes, swap};
  const std::uint32_t version = (word(124) >> (swap ? 16 : 0)) & 0xFFFF;
  if (version == 0x0200) {
    // 7.3: an HDF5 file after the 512-byte header. HDF5's reader is not safe on
    // damaged files (fuzzing found overlapping copies and overruns inside
    // H5HG_read within minutes), and a table never needs 7.3's 2 GB variables.
    throw InputError(path + ": a MATLAB 7.3 (HDF5) file, which ipwalk does not read (HDF5's reader is not safe on "
                            "damaged files); save it as a level-5 file: save(file, 'C', '-v7')");
  }
  if (version != 0x0100) {
    throw InputError(path + ": not a MATLAB level 5 file (header version 0x" + hex4(version) + ", not 0x0100)");
  }
  Budget budget;
  check_elements(path, 128, bytes.size(), false, 0, word, budget);
}

}  // namespace ipwalk::detail
