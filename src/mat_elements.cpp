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
#include <vector>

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

/// Per-file budgets. matio allocates a variable of about 200 bytes for every
/// array and struct or cell slot, copies every field name once per struct
/// element, converts every value to its class's type (an int8-stored double
/// takes 8 bytes for 1; a complex array twice) and reads every variable
/// before C: a few kB of compressed file could otherwise take gigabytes and
/// tens of seconds (fuzzing and an adversarial review found each). A table
/// and its metadata are a few dozen arrays; 10^6 rows are 3 x 10^6 values.
constexpr std::size_t kMaxArrays = 10000;             ///< arrays, and struct or cell slots
constexpr std::size_t kMaxValues = std::size_t{1} << 23;     ///< numbers and characters
constexpr std::size_t kMaxNameBytes = std::size_t{1} << 24;  ///< field-name bytes as matio copies them
constexpr std::size_t kMaxFieldName = 4096;                  ///< bytes per field name (MATLAB's are 64)
constexpr std::size_t kMaxInflatedBytes = std::size_t{64} << 20;  ///< inflated content, all elements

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

/// A subelement: {type, bytes, offset of its data, small, offset of the
/// next one}; a small element is one 8-byte tag holding its data, a full
/// one is padded to 8 bytes.
struct Subelement {
  std::uint32_t type = 0;
  std::size_t bytes = 0, data = 0;
  bool small = false;  ///< data inside the tag (at most 4 bytes)
  std::size_t next = 0;
};

/// The subelement whose tag is at byte `sub`.
Subelement read_subelement(std::size_t sub, const Words& word) {
  const std::uint32_t tag = word(sub);
  if ((tag >> 16) != 0) return {tag & 0xFFFF, tag >> 16, sub + 4, true, sub + 8};
  const std::size_t bytes = word(sub + 4);
  return {tag, bytes, sub + 8, false, sub + (8 + bytes + 7) / 8 * 8};
}

/// The `index`-th subelement of the array at byte `at`, or type 0 if the
/// array ends first.
Subelement subelement(std::size_t at, std::size_t size, int index, const Words& word) {
  std::size_t sub = at + 8;
  for (int i = 0; i < index && sub + 8 <= at + 8 + size; ++i) sub = read_subelement(sub, word).next;
  if (sub + 8 > at + 8 + size) return {};
  return read_subelement(sub, word);
}

/// Every subelement of the array at byte `at` (`size` bytes), in order.
std::vector<Subelement> subelements(std::size_t at, std::size_t size, const Words& word) {
  std::vector<Subelement> out;
  for (std::size_t sub = at + 8; sub + 8 <= at + 8 + size; sub = out.back().next) out.push_back(read_subelement(sub, word));
  return out;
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

/// What the file has used of the per-file budgets so far.
struct Budget {
  std::size_t arrays = 0, slots = 0;  ///< up to kMaxArrays each
  std::size_t values = 0;             ///< numbers and characters, up to kMaxValues
  std::size_t name_bytes = 0;         ///< field names times struct elements, up to kMaxNameBytes
  std::size_t inflated = 0;           ///< bytes inflated, up to kMaxInflatedBytes
};

/// Throws unless `used` is within `limit` (`what` and `hint` say of what).
void within(const std::string& path, std::size_t used, std::size_t limit, const std::string& what, const char* hint) {
  if (used > limit) {
    throw InputError(path + ": the file holds more than " + std::to_string(limit) + " " + what + "; " + hint);
  }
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

/// The fewest bytes per character of a char array's data type (0: none).
std::size_t char_bytes(std::uint32_t type) {
  switch (type) {
    case 16: return 1;  // miUTF8
    case 17: return 2;  // miUTF16
    case 18: return 4;  // miUTF32
    default: return value_bytes(type);
  }
}

/// A numeric array's real part (its fourth subelement), and a complex one's
/// imaginary part (the fifth), hold at least as many values as its
/// dimensions say: matio reads by the dimensions, on into whatever follows
/// (the next field, or past the end of the file); so does a char array's
/// data, at its type's fewest bytes a character. Numeric and char values
/// count against the file's budget, a complex one twice.
void check_values(const std::string& path, std::size_t at, std::size_t size, std::size_t count, const Words& word,
                  Budget& budget) {
  const std::uint32_t flags = word(at + 16), array_class = flags & 0xFF;
  const bool numeric = array_class >= 6 && array_class <= 15, complex = (flags & 0x800u) != 0;  // mxDOUBLE .. mxUINT64
  if (array_class != 4 && !numeric) return;  // mxCHAR_CLASS
  budget.values += complex ? 2 * count : count;  // count <= size: no overflow
  within(path, budget.values, kMaxValues, "numbers and characters in all", "a table of 10^6 rows holds 3 x 10^6");
  if (count == 0) return;
  for (int part = 3; part <= (numeric && complex ? 4 : 3); ++part) {
    const Subelement data = subelement(at, size, part, word);
    const std::size_t each = numeric ? value_bytes(data.type) : char_bytes(data.type);
    if (each == 0 || data.bytes / each < count) {
      throw InputError(path + ": damaged MATLAB file (the array at byte " + std::to_string(at) + " has " +
                       std::to_string(count) + " elements but its " + (part == 3 ? "" : "imaginary ") + "data holds " +
                       std::to_string(each ? data.bytes / each : 0) + ")");
    }
  }
}

/// A struct's field-name length (its fourth subelement) must be the compact
/// 4-byte element matio assumes (it takes the second word of the tag as the
/// length, whatever the tag says), within 1..kMaxFieldName, and the names
/// (the fifth) must follow inside the array (matio would take the next
/// element of the file for them). Returns {name length, fields}.
std::array<std::size_t, 2> struct_fields(const std::string& path, std::size_t at, std::size_t size, const Words& word) {
  const std::string where = "the struct at byte " + std::to_string(at);
  const Subelement length = subelement(at, size, 3, word), names = subelement(at, size, 4, word);
  if (!length.small || length.type != kMiInt32 || length.bytes != 4) {
    throw InputError(path + ": damaged MATLAB file (" + where + " has no compact miINT32 field-name length)");
  }
  const std::size_t name_bytes = word(length.data);
  if (name_bytes == 0 || name_bytes > kMaxFieldName) {
    throw InputError(path + ": damaged MATLAB file (" + where + " has field names of " + std::to_string(name_bytes) +
                     " bytes; 1 to " + std::to_string(kMaxFieldName) + " are read)");
  }
  if (names.type == 0) throw InputError(path + ": damaged MATLAB file (" + where + " ends before its field names)");
  return {name_bytes, names.bytes / name_bytes};
}

/// A cell array or struct: matio allocates and clears one pointer per
/// element and field before reading any, and each takes an element of at
/// least an 8-byte tag in the file, so more slots than size / 8 is a damaged
/// file (a 40 kB struct of 30,000 x 30,000 would claim 7 GB). Slots, and
/// the field names matio copies once per element, count against the file's
/// budget. `names`: the struct's {name length, fields}; {0, 1} for a cell.
void check_container(const std::string& path, std::size_t at, std::size_t size, std::size_t count,
                     const std::array<std::size_t, 2>& names, const Words& word, Budget& budget) {
  const std::uint32_t array_class = word(at + 16) & 0xFF;
  if (array_class != 1 && array_class != 2) return;  // mxCELL_CLASS, mxSTRUCT_CLASS
  const std::size_t name_bytes = names[0], fields = names[1];
  if (fields != 0 && count > size / 8 / fields) {
    throw InputError(path + ": damaged MATLAB file (the " + (array_class == 2 ? "struct" : "cell array") +
                     " at byte " + std::to_string(at) + " claims " + std::to_string(count) + " x " +
                     std::to_string(fields) + " values, more than its " + std::to_string(size) + " bytes can hold)");
  }
  budget.slots += count * fields;  // count * fields <= size / 8: no overflow
  within(path, budget.slots, kMaxArrays, "struct and cell values in all", "a controller table needs a few dozen");
  budget.name_bytes += std::max<std::size_t>(count, 1) * fields * name_bytes;  // <= size * kMaxFieldName
  within(path, budget.name_bytes, kMaxNameBytes, "bytes of field names in all (per struct element)",
         "MATLAB's names are at most 64 bytes");
}

/// The zlib stream in bytes [at, at + size) of `bytes`, inflated; refused if
/// it is damaged, cut short or inflates beyond `allowed` bytes.
std::string inflate_element(const std::string& where, const std::string& bytes, std::size_t at, std::size_t size,
                            std::size_t allowed) {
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
    if (out.size() > allowed) status = Z_MEM_ERROR;
    if (status == Z_BUF_ERROR && zs.avail_in == 0) break;  // the stream stops before its end
  }
  inflateEnd(&zs);
  const std::string element = "the compressed element at byte " + std::to_string(at - 8);
  if (out.size() > allowed) {
    throw InputError(where + ": the compressed elements inflate to more than " + std::to_string(kMaxInflatedBytes >> 20) +
                     " MiB in all (" + element + " and those before it)");
  }
  if (status != Z_STREAM_END) {
    throw InputError(where + ": damaged MATLAB file (" + element + " is " +
                     (status == Z_BUF_ERROR ? "cut short" : "not a valid zlib stream") + ")");
  }
  return out;
}

void check_array(const std::string& path, std::size_t at, std::size_t size, bool nested, int depth, const Words& word,
                 Budget& budget);

/// Every element in [at, end) lies inside it, and so, recursively, does every
/// subelement of an array (8-byte aligned; a small element is one 8-byte tag
/// holding at most 4 bytes). At the top level (`nested` false) only arrays
/// and, in the file itself, compressed elements: matio stops at anything
/// else, so a variable after it would be checked here but never read.
void check_elements(const std::string& path, std::size_t at, std::size_t end, bool nested, int depth, const Words& word,
                    Budget& budget) {
  if (depth > 32) throw InputError(path + ": damaged MATLAB file (arrays nested more than 32 deep)");
  while (at < end) {
    if (end - at < 8) throw InputError(path + ": truncated MATLAB file (a partial element tag at byte " + std::to_string(at) + ")");
    const std::uint32_t type = word(at);
    const std::string element = "the element at byte " + std::to_string(at);
    if ((type >> 16) > 4) {
      throw InputError(path + ": damaged MATLAB file (" + element + " is a small data element of " +
                       std::to_string(type >> 16) + " bytes; at most 4 fit in its tag)");
    }
    if (!nested && (type != kMiMatrix && (type != kMiCompressed || depth != 0))) {
      throw InputError(path + ": damaged MATLAB file (" + element + ", a variable, is of data type " +
                       std::to_string(type & 0xFFFF) + ", not miMATRIX" + (depth == 0 ? " or miCOMPRESSED)" : ")"));
    }
    if ((type >> 16) != 0) {  // small element: its data inside the tag
      at += 8;
      continue;
    }
    const std::size_t size = word(at + 4);
    if (size > end - at - 8) {
      throw InputError(path + ": truncated MATLAB file (" + element + " needs " + std::to_string(size + 8) + " bytes, " +
                       std::to_string(end - at) + " are left)");
    }
    if (type == kMiCompressed && depth == 0) {
      const std::string content = inflate_element(path, word.bytes, at + 8, size, kMaxInflatedBytes - budget.inflated);
      budget.inflated += content.size();
      check_elements(path + " (inflated element at byte " + std::to_string(at) + ")", 0, content.size(), false, depth + 1,
                     Words{content, word.swap}, budget);
    } else if (type == kMiCompressed) {
      throw InputError(path + ": damaged MATLAB file (a compressed element inside another at byte " + std::to_string(at) + ")");
    }
    if (type == kMiMatrix) check_array(path, at, size, nested, depth, word, budget);
    at += nested ? (8 + size + 7) / 8 * 8 : 8 + size;
  }
}

/// The array at byte `at` (its size a multiple of 8 already: matio steps
/// over a struct's fields and a cell's contents without padding) is laid out
/// as MATLAB writes it and as matio reads it, so that the two walk it alike:
/// its dimensions a whole number of miINT32 in a full tag (matio pads only after
/// an odd rank), a field's or cell's name empty (matio reads only its tag
/// there), a struct's names exactly fields x name length, and exactly the
/// subelements its class has (flags, dimensions, name, then the real and
/// imaginary data, the char data, the cell's arrays or the struct's name
/// length, names and fields): nothing that matio could take for something
/// this check did not see.
void check_layout(const std::string& path, std::size_t at, std::size_t size, std::size_t count,
                  const std::array<std::size_t, 2>& names, bool nested, const Words& word) {
  const std::string where = path + ": damaged MATLAB file (the array at byte " + std::to_string(at);
  const std::vector<Subelement> sub = subelements(at, size, word);
  const std::uint32_t flags = word(at + 16), array_class = flags & 0xFF;
  if (sub.size() < 3 || sub[1].small || sub[1].bytes % 4 != 0 || sub[1].bytes < 8) {
    throw InputError(where + " has no full miINT32 dimensions of rank 2 or more)");
  }
  if (sub[2].type != 1 || (nested && (sub[2].small || sub[2].bytes != 0))) {
    throw InputError(where + (nested ? ", a struct field or cell content, has not the empty miINT8 name matio expects)"
                                     : " has no miINT8 name)"));
  }
  std::size_t expected = 4, first_array = sub.size();  // numeric and char: flags, dims, name, data
  if (array_class >= 6 && (flags & 0x800u) != 0) expected = 5;  // and the imaginary part
  if (array_class == 1) {  // mxCELL_CLASS
    expected = 3 + count;
    first_array = 3;
  } else if (array_class == 2) {  // mxSTRUCT_CLASS
    if (sub[4].small || sub[4].type != 1 || sub[4].bytes != names[0] * names[1]) {
      throw InputError(where + ", a struct, has " + std::to_string(sub[4].bytes) + " bytes of names, not a multiple of " +
                       std::to_string(names[0]) + " in a full miINT8 element)");
    }
    expected = 5 + count * names[1];
    first_array = 5;
  }
  if (sub.size() != expected) {
    throw InputError(where + " has " + std::to_string(sub.size()) + " parts where its class and size need " +
                     std::to_string(expected) + ")");
  }
  for (std::size_t i = first_array; i < sub.size(); ++i) {
    if (sub[i].small || sub[i].type != kMiMatrix) {
      throw InputError(where + ": its value " + std::to_string(i - first_array + 1) + " is not an array)");
    }
  }
}

/// The array at byte `at` (`size` bytes): its flags, class and dimensions,
/// its layout and subelements, its data and slots, against the file's
/// budgets.
void check_array(const std::string& path, std::size_t at, std::size_t size, bool nested, int depth, const Words& word,
                 Budget& budget) {
  if (size % 8 != 0) {
    throw InputError(path + ": damaged MATLAB file (the " + (nested ? "array" : "variable") + " at byte " +
                     std::to_string(at) + " has " + std::to_string(size) + " bytes, not a multiple of 8)");
  }
  within(path, ++budget.arrays, kMaxArrays, "arrays (struct fields and cell contents included)",
         "a controller table needs a few dozen");
  const std::optional<std::size_t> count = check_array_dims(path, at, size, word);
  check_elements(path, at + 8, at + 8 + size, true, depth + 1, word, budget);
  if (count) {
    const bool is_struct = (word(at + 16) & 0xFF) == 2;  // mxSTRUCT_CLASS
    const std::array<std::size_t, 2> names = is_struct ? struct_fields(path, at, size, word) : std::array<std::size_t, 2>{0, 1};
    check_values(path, at, size, *count, word, budget);
    check_container(path, at, size, *count, names, word, budget);
    check_layout(path, at, size, *count, names, nested, word);
  }
}

}  // namespace

void check_mat_elements(const std::string& path, const std::string& bytes) {
  if (bytes.size() < 128) throw InputError(path + ": not a MATLAB file (" + std::to_string(bytes.size()) + " bytes)");
  const bool swap = bytes[126] == 'M' && bytes[127] == 'I';
  // Level 4 files cannot hold a struct (and matio allocates whatever their
  // 20-byte header claims): only level 5 headers are read.
  if (!swap && !(bytes[126] == 'I' && bytes[127] == 'M')) {
    throw InputError(path + ": not a MATLAB level 5 file (the struct C needs one)");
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
