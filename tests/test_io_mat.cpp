// The .mat reader (io_mat.cpp) and the structural check made before matio
// reads a file (mat_elements.cpp): round trips, damaged and hostile files.
#include "ipwalk/io.hpp"

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <tuple>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>
#include <matio.h>
#include <zlib.h>

#include "fixtures.hpp"

namespace ipwalk {
namespace {

class MatFiles : public ::testing::Test {
 protected:
  std::string path(const std::string& name) const {
    const auto dir = std::filesystem::temp_directory_path() / ("ipwalk-test-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    return (dir / name).string();
  }
};

TEST_F(MatFiles, RoundTripIsIdentical) {
  MatTables t;
  t.speeds = {0.0, 0.5, 1.0 / 3.0 + 1.0, 2.5573423705088847};
  t.targets = {0.6393355926272212, 1.2786711852544423};
  t.push_off = {{12.0, 6.0, 0.1, 0.0}, {11.0, 7.0, 1.0 / 7.0, 0.0}};
  t.step_angle = {{0.4, 0.2, 0.25, 0.3}, {0.41, 0.21, 0.26, 0.31}};
  const std::string file = path("roundtrip.mat");
  write_mat(file, t);
  const MatTables back = read_mat(file);
  EXPECT_EQ(back.speeds, t.speeds);
  EXPECT_EQ(back.targets, t.targets);
  EXPECT_EQ(back.push_off, t.push_off);
  EXPECT_EQ(back.step_angle, t.step_angle);
  // read_table picks the column nearest to the requested target.
  const ControllerTable second = read_table(file, 1.2);
  EXPECT_EQ(second.push_off(), t.push_off[1]);
  const ControllerTable first = read_table(file, 0.5);
  EXPECT_EQ(first.step_angle(), t.step_angle[0]);
  // Without a target, a file of several tables is refused, naming them.
  try {
    read_table(file);
    ADD_FAILURE() << "a two-column .mat was read without a target";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("wTarget = 0.6393355926272212, 1.2786711852544423"), std::string::npos) << e.what();
  }
}

// The authors' C also carries the parameters and the stability bounds: the
// config as a nested struct (C.config.walker.mass ...) and C.stability's
// per-target rows, read here with matio itself; read_mat still reads the
// four table fields.
TEST_F(MatFiles, ConfigAndStabilityAreWrittenAsStructs) {
  const Config config = load_config(std::string(IPWALK_SOURCE_DIR) + "/grids/ranger-paper.yaml");
  MatTables t;
  t.speeds = {0.0, 1.0, 2.5573423705088847};
  t.targets = {1.2786711852544423};
  t.push_off = {{12.0, 6.0, 0.0}};
  t.step_angle = {{0.4, 0.3, 0.2}};
  t.config = to_json(config);
  t.stability = {{"method", "test"}, {"goalSetLower", {1.1}}, {"goalSetUpper", {1.5}}, {"maxStepsToGoal", {nullptr}}};
  const std::string file = path("config.mat");
  write_mat(file, t);
  EXPECT_EQ(read_mat(file).push_off, t.push_off);
  mat_t* mat = Mat_Open(file.c_str(), MAT_ACC_RDONLY);
  ASSERT_NE(mat, nullptr);
  matvar_t* c = Mat_VarRead(mat, "C");
  ASSERT_NE(c, nullptr);
  const auto number = [&](matvar_t* parent, const char* name) {
    matvar_t* v = parent ? Mat_VarGetStructFieldByName(parent, name, 0) : nullptr;
    EXPECT_NE(v, nullptr) << name;
    return v && v->class_type == MAT_C_DOUBLE ? static_cast<const double*>(v->data)[0] : -1.0;
  };
  matvar_t* cfg = Mat_VarGetStructFieldByName(c, "config", 0);
  ASSERT_NE(cfg, nullptr);
  EXPECT_EQ(number(Mat_VarGetStructFieldByName(cfg, "walker", 0), "mass"), config.walker.mass);
  EXPECT_EQ(number(Mat_VarGetStructFieldByName(cfg, "disturbance", 0), "push_off"), config.disturbance.push_off);
  matvar_t* targets = Mat_VarGetStructFieldByName(cfg, "targets", 0);
  ASSERT_NE(targets, nullptr);
  EXPECT_EQ(targets->dims[1], config.targets.size());
  matvar_t* stability = Mat_VarGetStructFieldByName(c, "stability", 0);
  ASSERT_NE(stability, nullptr);
  EXPECT_EQ(number(stability, "goalSetLower"), 1.1);
  EXPECT_EQ(number(stability, "goalSetUpper"), 1.5);
  EXPECT_TRUE(std::isnan(number(stability, "maxStepsToGoal"))) << "null is NaN";
  matvar_t* method = Mat_VarGetStructFieldByName(stability, "method", 0);
  ASSERT_NE(method, nullptr);
  EXPECT_EQ(method->class_type, MAT_C_CHAR);
  Mat_VarFree(c);
  Mat_Close(mat);
}

/// A one-column table written with matio itself, its C.config the given
/// value (taken over and freed).
void write_with_config(const std::string& file, matvar_t* config) {
  mat_t* mat = Mat_CreateVer(file.c_str(), nullptr, MAT_FT_MAT5);
  ASSERT_NE(mat, nullptr);
  const char* fields[] = {"wMeasured", "wTarget", "p", "phi", "config"};
  std::size_t one[2] = {1, 1}, column[2] = {2, 1};
  matvar_t* c = Mat_VarCreateStruct("C", 2, one, fields, 5);
  double speeds[2] = {0.0, 2.5573423705088847}, target = 1.28, p[2] = {6.0, 6.0}, phi[2] = {0.3, 0.3};
  Mat_VarSetStructFieldByName(c, "wMeasured", 0, Mat_VarCreate(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, column, speeds, 0));
  Mat_VarSetStructFieldByName(c, "wTarget", 0, Mat_VarCreate(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, one, &target, 0));
  Mat_VarSetStructFieldByName(c, "p", 0, Mat_VarCreate(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, column, p, 0));
  Mat_VarSetStructFieldByName(c, "phi", 0, Mat_VarCreate(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, column, phi, 0));
  Mat_VarSetStructFieldByName(c, "config", 0, config);
  EXPECT_EQ(Mat_VarWrite(mat, c, MAT_COMPRESSION_NONE), 0);
  Mat_VarFree(c);
  Mat_Close(mat);
}

// C.config is read back as what write_mat could keep of it (so that the CLI
// can warn about a table designed under another config): the whole config
// exactly, and every shape of value as mat_round_trip says.
TEST_F(MatFiles, ConfigReadsBackAsItsRoundTrip) {
  const Config config = load_config(std::string(IPWALK_SOURCE_DIR) + "/grids/ranger-paper.yaml");
  MatTables t;
  t.speeds = {0.0, 2.5573423705088847};
  t.targets = {1.2786711852544423};
  t.push_off = {{12.0, 0.0}};
  t.step_angle = {{0.4, 0.2}};
  t.config = to_json(config);
  const std::string file = path("config-back.mat");
  write_mat(file, t);
  EXPECT_EQ(read_mat(file).config, to_json(config));  // integers come back as doubles: equal in value
  EXPECT_EQ(mat_round_trip(to_json(config)), to_json(config));
  t.config = {{"one", {2.5}}, {"empty", nlohmann::json::array()}, {"text", ""}, {"word", "x y"},
              {"gaps", {1.0, nullptr, 3.0}}, {"flag", true}, {"nothing", nullptr}, {"mixed", {1.0, "a"}},
              {"nested", {{"deeper", {{"n", 7}}}, {"off", false}}}, {"hollow", nlohmann::json::object()}};
  write_mat(file, t);
  const nlohmann::json back = read_mat(file).config;
  EXPECT_EQ(back, mat_round_trip(t.config)) << back.dump();
  EXPECT_EQ(back["one"], 2.5);
  EXPECT_FALSE(back.contains("flag"));
  EXPECT_FALSE(back.contains("mixed"));
  EXPECT_EQ(back["gaps"], nlohmann::json({1.0, nullptr, 3.0}));
  EXPECT_EQ(back["nested"], nlohmann::json({{"deeper", {{"n", 7.0}}}}));
  EXPECT_FALSE(back.contains("hollow"));
  // Text as MATLAB saves it (UTF-16) reads back where it is ASCII.
  {
    const char* names[] = {"name", "note"};
    std::size_t one[2] = {1, 1}, six[2] = {1, 6}, two[2] = {1, 2};
    matvar_t* carried = Mat_VarCreateStruct(nullptr, 2, one, names, 2);
    std::uint16_t ascii[6] = {'r', 'a', 'n', 'g', 'e', 'r'}, other[2] = {'x', 0x00e9};
    Mat_VarSetStructFieldByName(carried, "name", 0, Mat_VarCreate(nullptr, MAT_C_CHAR, MAT_T_UINT16, 2, six, ascii, 0));
    Mat_VarSetStructFieldByName(carried, "note", 0, Mat_VarCreate(nullptr, MAT_C_CHAR, MAT_T_UINT16, 2, two, other, 0));
    write_with_config(file, carried);
    EXPECT_EQ(read_mat(file).config, nlohmann::json({{"name", "ranger"}})) << read_mat(file).config.dump();
  }
  // A config of nothing ipwalk reads (here an int32) reads back as none, not
  // as {} (which the CLI would take for another config: a review found it).
  {
    const char* names[] = {"count"};
    std::size_t one[2] = {1, 1};
    matvar_t* carried = Mat_VarCreateStruct(nullptr, 2, one, names, 1);
    std::int32_t count = 3;
    Mat_VarSetStructFieldByName(carried, "count", 0, Mat_VarCreate(nullptr, MAT_C_INT32, MAT_T_INT32, 2, one, &count, 0));
    write_with_config(file, carried);
    EXPECT_TRUE(read_mat(file).config.is_null()) << read_mat(file).config.dump();
  }
  // A file without C.config reads back none.
  t.config = nullptr;
  write_mat(file, t);
  EXPECT_TRUE(read_mat(file).config.is_null());
}

/// Writes a .mat file with matio directly, to make malformed layouts.
void write_raw(const std::string& file, const std::vector<std::pair<std::string, std::vector<std::size_t>>>& fields,
               bool as_struct = true) {
  mat_t* mat = Mat_CreateVer(file.c_str(), nullptr, MAT_FT_MAT5);
  ASSERT_NE(mat, nullptr);
  if (!as_struct) {
    std::vector<double> data(4, 1.0);
    std::size_t dims[2] = {2, 2};
    matvar_t* v = Mat_VarCreate("C", MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, data.data(), 0);
    Mat_VarWrite(mat, v, MAT_COMPRESSION_NONE);
    Mat_VarFree(v);
    Mat_Close(mat);
    return;
  }
  std::vector<const char*> names;
  for (const auto& f : fields) names.push_back(f.first.c_str());
  std::size_t one[2] = {1, 1};
  matvar_t* c = Mat_VarCreateStruct("C", 2, one, names.data(), static_cast<unsigned>(names.size()));
  for (const auto& [name, dims] : fields) {
    std::vector<double> data(dims[0] * dims[1]);
    for (std::size_t i = 0; i < data.size(); ++i) data[i] = 0.1 * static_cast<double>(i);
    std::size_t d[2] = {dims[0], dims[1]};
    Mat_VarSetStructFieldByName(c, name.c_str(), 0, Mat_VarCreate(nullptr, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, d, data.data(), 0));
  }
  Mat_VarWrite(mat, c, MAT_COMPRESSION_NONE);
  Mat_VarFree(c);
  Mat_Close(mat);
}

TEST_F(MatFiles, MalformedFilesGiveClearErrors) {
  const auto error_of = [&](const std::string& file) {
    try {
      read_table(file);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const std::string missing = path("missing.mat");
  write_raw(missing, {{"wMeasured", {5, 1}}, {"wTarget", {1, 2}}, {"p", {5, 2}}});
  EXPECT_NE(error_of(missing).find("no field 'phi'"), std::string::npos) << error_of(missing);

  const std::string shape = path("shape.mat");
  write_raw(shape, {{"wMeasured", {5, 1}}, {"wTarget", {1, 2}}, {"p", {5, 3}}, {"phi", {5, 2}}});
  EXPECT_NE(error_of(shape).find("'C.p' must be 5 x 2"), std::string::npos) << error_of(shape);

  const std::string plain = path("plain.mat");
  write_raw(plain, {}, false);
  EXPECT_NE(error_of(plain).find("not a struct"), std::string::npos) << error_of(plain);

  const std::string junk = path("junk.mat");
  std::ofstream(junk) << "not a mat file";
  EXPECT_NE(error_of(junk).find("junk.mat"), std::string::npos);
}

/// A table of 10 nodes and one target, as `design --format mat` writes it.
MatTables ten_nodes(double target) {
  MatTables t;
  for (int i = 0; i < 10; ++i) {
    t.speeds.push_back(0.25 * i);
    t.push_off.resize(1);
    t.step_angle.resize(1);
    t.push_off[0].push_back(1.0 + 0.5 * i);
    t.step_angle[0].push_back(0.2 + 0.01 * i);
  }
  t.targets = {target};
  return t;
}

// Issue 7, items 4 and 6: a file cut anywhere (inside the field-name table:
// a null read in matio; after the header: uninitialised data) is refused.
TEST_F(MatFiles, TruncatedFilesAreRefusedAtEveryLength) {
  const std::string whole = path("whole.mat");
  write_mat(whole, ten_nodes(1.2786711852544423));
  std::ifstream in(whole, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 600u);
  EXPECT_NO_THROW(read_table(whole));
  const std::string cut = path("cut.mat");
  for (std::size_t length = 0; length < bytes.size(); ++length) {
    std::ofstream(cut, std::ios::binary | std::ios::trunc).write(bytes.data(), static_cast<std::streamsize>(length));
    try {
      read_table(cut);
      ADD_FAILURE() << "read a file cut to " << length << " of " << bytes.size() << " bytes";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("cut.mat"), std::string::npos) << e.what();
    }
  }
}

// Issue 7, item 7: a NaN wTarget used to pick column 0 whatever --target said.
TEST_F(MatFiles, NonFiniteTargetsAreRefused) {
  for (double bad : {std::nan(""), std::numeric_limits<double>::infinity()}) {
    const std::string file = path("nan-target.mat");
    write_mat(file, ten_nodes(bad));
    try {
      read_table(file, 1.2);
      ADD_FAILURE() << "accepted wTarget " << bad;
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("C.wTarget(1)"), std::string::npos) << what;
      EXPECT_NE(what.find("not finite"), std::string::npos) << what;
    }
  }
  const std::string file = path("target.mat");
  write_mat(file, ten_nodes(1.0));
  EXPECT_THROW(read_table(file, std::nan("")), InputError);
}

// Found by tests/fuzz/fuzz_mat: byte counts and dimensions that matio trusts
// (gigabytes cleared for a 3.7 million-element struct, a field-name table of
// 3 GB, a field read on past its data) are refused before matio reads.
TEST_F(MatFiles, DamagedCountsAreRefusedBeforeMatioReads) {
  const std::string whole = path("whole.mat");
  write_mat(whole, ten_nodes(1.2786711852544423));
  std::ifstream in(whole, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto u32 = [&](std::size_t at) {
    std::uint32_t v = 0;
    std::memcpy(&v, bytes.data() + at, 4);
    return v;
  };
  // The layout matio writes: struct C's dimensions, its field-name table, the first field's rows.
  ASSERT_EQ(u32(0x7c), 0x4d490100u);  // version 0x0100, then "IM"
  ASSERT_EQ(u32(0x90) & 0xFF, 2u);  // mxSTRUCT_CLASS
  ASSERT_EQ(u32(0xa0), 1u);
  ASSERT_EQ(u32(0xbc), 40u);
  ASSERT_EQ(u32(0x108), 10u);
  for (const auto& [at, value, words] : std::vector<std::tuple<std::size_t, std::uint32_t, std::string>>{
           {0xa0, 0x00380001u, "claims more elements"}, {0xa0, 100u, "claims 100 x 4 values"},
           {0xbc, 0xbac30028u, "needs"}, {0x108, 11u, "data holds 10"},
           // Classes whose readers in matio trust counts the check does not know.
           {0x90, 5u, "class 5 (sparse)"}, {0x90, 3u, "(object)"}, {0x90, 17u, "(opaque)"}, {0x90, 0u, "no such class"},
           {0x7c, 0x4d490300u, "header version 0x0300, not 0x0100"}}) {
    std::string damaged = bytes;
    std::memcpy(damaged.data() + at, &value, 4);
    const std::string file = path("damaged.mat");
    std::ofstream(file, std::ios::binary | std::ios::trunc) << damaged;
    try {
      read_table(file);
      ADD_FAILURE() << "read a file with " << value << " at byte " << at;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  }
  // The fuzzer's findings, as found (tests/fuzz/regressions/): a level-4
  // header claiming a 1.8 GB matrix (level 4 cannot hold the struct C), a
  // 3 GB field-name table, a 3.7 million-element struct, dimensions tagged
  // with another data type or array flags with another tag (matio reads
  // both from where they belong anyway: 4 x 10^9 slots).
  for (const auto& [name, words] : std::vector<std::pair<std::string, std::string>>{
           {"mat-level4-oom.mat", "level 5"}, {"mat-fieldnames-timeout.mat", "needs"},
           {"mat-struct-dims-oom.mat", "claims more elements"}, {"mat-dims-type-oom.mat", "not miINT32"},
           {"mat-flags-type-oom.mat", "does not start with its array flags"}}) {
    try {
      read_table(testing::source_path("tests/fuzz/regressions/" + name));
      ADD_FAILURE() << "read " << name;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  }
}

// Little-endian 32-bit words, as bytes.
std::string words32(std::initializer_list<std::uint32_t> words) {
  std::string out;
  for (std::uint32_t w : words) out.append(reinterpret_cast<const char*>(&w), 4);
  return out;
}

// An miMATRIX element of `body` (its subelements).
std::string matrix_element(const std::string& body) {
  return words32({14, static_cast<std::uint32_t>(body.size())}) + body;
}

// `element` deflated into one miCOMPRESSED element, its stream cut to at most
// `keep` bytes.
std::string deflated(const std::string& element, std::size_t keep = std::string::npos) {
  uLongf size = compressBound(static_cast<uLong>(element.size()));
  std::string z(size, '\0');
  EXPECT_EQ(compress(reinterpret_cast<Bytef*>(z.data()), &size, reinterpret_cast<const Bytef*>(element.data()),
                     static_cast<uLong>(element.size())), Z_OK);
  z.resize(std::min<std::size_t>(size, keep));
  return words32({15, static_cast<std::uint32_t>(z.size())}) + z;
}

// Found by tests/fuzz/fuzz_mat in CI: a compressed element (miCOMPRESSED,
// as MATLAB's -v7 writes) was checked only as a whole, so dimensions inside
// it reached matio unchecked (2.2 GB for one 40 kB input). Its content is
// now inflated and checked like the rest; a sound compressed file still reads.
TEST_F(MatFiles, CompressedElementsAreCheckedInside) {
  const std::string whole = path("plain.mat");
  write_mat(whole, ten_nodes(1.2786711852544423));
  std::ifstream in(whole, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // The file's one element (struct C), deflated into one miCOMPRESSED element.
  const auto compressed_file = [&](const std::string& element, std::size_t keep) {
    const std::string file = path("compressed.mat");
    std::ofstream(file, std::ios::binary | std::ios::trunc) << bytes.substr(0, 128) + deflated(element, keep);
    return file;
  };
  const std::string element = bytes.substr(128);
  const ControllerTable sound = read_table(compressed_file(element, element.size() * 2));
  EXPECT_EQ(sound.speeds(), read_table(whole).speeds());
  EXPECT_EQ(sound.push_off(), read_table(whole).push_off());
  // The struct's dimensions (1 x 3.7 million) and the first field's rows (11
  // for 10 values), each inside the compressed element; and a cut stream.
  for (const auto& [at, value, words] : std::vector<std::tuple<std::size_t, std::uint32_t, std::string>>{
           {0xa0, 0x00380001u, "claims more elements"}, {0x108, 11u, "data holds 10"}, {0, 0u, "cut short"}}) {
    std::string damaged = element;
    if (at != 0) std::memcpy(damaged.data() + at - 128, &value, 4);
    const std::string file = compressed_file(damaged, at != 0 ? damaged.size() * 2 : 40);
    try {
      read_table(file);
      ADD_FAILURE() << "read a compressed file with " << value << " at byte " << at;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("compressed.mat"), std::string::npos) << e.what();
    }
  }
}

// A level-5 file of one miCOMPRESSED element holding `element`.
std::string compressed_element_file(const std::string& file, const std::string& element) {
  std::string header(116, ' ');
  header.replace(0, 10, "MATLAB 5.0");
  header += std::string(8, '\0') + words32({0x4d490100u});
  std::ofstream(file, std::ios::binary | std::ios::trunc) << header + deflated(element);
  return file;
}

// Struct C of 1 x n slots, each `slot` (8 bytes).
std::string struct_element(std::uint32_t n, const std::string& slot) {
  std::string body = words32({6, 8, 2, 0}) + words32({5, 8, 1, n}) + words32({0x00010001u}) + std::string("C\0\0\0", 4) +
                     words32({0x00040005u, 8}) + words32({1, 8}) + std::string("a\0\0\0\0\0\0\0", 8);
  for (std::uint32_t i = 0; i < n; ++i) body += slot;
  return matrix_element(body);
}

// A 1 x n double array x stored as n int8 zeros (matio converts them to 8 n bytes).
std::string int8_double_element(std::uint32_t n) {
  std::string body = words32({6, 8, 6, 0}) + words32({5, 8, 1, n}) + words32({0x00010001u}) + std::string("x\0\0\0", 4) +
                     words32({1, n}) + std::string((n + 7) / 8 * 8, '\0');
  return matrix_element(body);
}

// matio allocates a variable of about 200 bytes for every array and struct
// slot: a 23 kB compressed file of 2 x 10^6 empty fields took 8 s and 440 MB
// (over 2 GB under ASan, the CI fuzz's out-of-memory finding). Arrays and
// slots are counted over the file, 10^4 of each at most, and so are numbers
// (2^23: matio converts each to its class's type); a few hundred read.
TEST_F(MatFiles, ArraysAndSlotsAreCountedInsideCompressedElements) {
  const std::string empty = words32({14, 0}), filler = words32({0x00010001u, 0});
  for (const auto& [element, words] : std::vector<std::pair<std::string, std::string>>{
           {struct_element(20000, empty), "holds more than 10000 arrays"},
           {struct_element(20000, filler), "holds more than 10000 struct and cell values in all"},
           {int8_double_element((1u << 23) + 1), "holds more than 8388608 numbers and characters in all"}}) {
    const std::string file = compressed_element_file(path("slots.mat"), element);
    try {
      read_table(file);
      ADD_FAILURE() << "read " << file << " (" << words << ")";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(file + " (inflated element at byte 128): the file"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  }
  // Under the counts, the same file reaches matio, which finds no table in it.
  try {
    read_table(compressed_element_file(path("few.mat"), struct_element(300, empty)));
    ADD_FAILURE() << "read a struct of 300 empty fields as a table";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).find("holds more than"), std::string::npos) << e.what();
  }
}

// An adversarial review's findings (tests/fuzz/regressions/mat-*), each
// accepted before, and the cases it built by hand:
// - a compact ("small") data element claiming more than the 4 bytes its tag
//   holds: matio read that many bytes of what followed (a table made of the
//   next element's bytes) or past the end of the file (uninitialised data);
// - a field-name length in a full 8-byte tag (matio takes the tag's second
//   word as the length: over 4 GB), a struct ending before its names (matio
//   takes the next element for them: 864 MB), a 1 MiB field name that matio
//   copies for each of 2,000 elements (2 GB, 19 s; byte-swapped too);
// - 2^25 int8 values stored as doubles (268 MB, 3.4 s; see
//   ArraysAndSlotsAreCountedInsideCompressedElements);
// - a second round, where the check and matio walked an array apart: dims
//   of 9-11 bytes (matio pads only after an odd rank), a field or cell of
//   8k + 4 bytes (matio steps over it unpadded, into bytes the check took
//   for padding), a field's name element (matio reads only its tag: the
//   field's data came from inside the name), a struct with fewer fields than
//   names (matio took the next variable), names not a multiple of their
//   length; each hid a table other than the one checked, or a 1 MiB field
//   name again (2 GB, 12-17 s from 1.4 kB);
// - variables matio stops at (a top-level small element, a variable whose
//   size is not a multiple of 8), a complex array without its imaginary
//   part, a char array with fewer bytes than characters (a third round),
//   and compressed elements inflating to more than 64 MiB in all.
TEST_F(MatFiles, AnAdversarialReviewsFindingsAreRefused) {
  for (const auto& [name, words] : std::vector<std::pair<std::string, std::string>>{
           {"mat-small-element-160-bytes.mat", "small data element of 160 bytes; at most 4 fit in its tag"},
           {"mat-small-element-past-eof.mat", "small data element of 8 bytes"},
           {"mat-small-element-compressed.mat", "small data element of 24 bytes"},
           {"mat-fieldname-length-full-tag.mat", "has no compact miINT32 field-name length"},
           {"mat-struct-without-names.mat", "ends before its field names"},
           {"mat-long-fieldname-oom.mat", "has field names of 1048576 bytes; 1 to 4096 are read"},
           {"mat-long-fieldname-swapped-oom.mat", "has field names of 1048576 bytes"},
           // The second round: where the check and matio walked an array apart.
           {"mat-dims-9-bytes.mat", "has no full miINT32 dimensions of rank 2 or more"},
           {"mat-cell-unpadded-oom.mat", "has 60 bytes, not a multiple of 8"},
           {"mat-field-unpadded-swapped-oom.mat", "has 60 bytes, not a multiple of 8"},
           {"mat-field-name-hides-data.mat", "has not the empty miINT8 name matio expects"},
           {"mat-field-name-hides-struct-oom.mat", "has not the empty miINT8 name matio expects"},
           {"mat-struct-fewer-fields.mat", "has 8 parts where its class and size need 9"},
           {"mat-names-not-multiple.mat", "has 43 bytes of names, not a multiple of 10"}}) {
    const std::string file = testing::source_path("tests/fuzz/regressions/" + name);
    const std::string error = testing::input_error_of([&] { read_table(file); });
    EXPECT_NE(error.find(file), std::string::npos) << name << ": " << error;
    EXPECT_NE(error.find(words), std::string::npos) << name << ": " << error;
  }
  const std::string sound = path("sound.mat");
  write_mat(sound, ten_nodes(1.2786711852544423));
  std::ifstream in(sound, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string header = bytes.substr(0, 128), c = bytes.substr(128);
  // A 0 x 0 double array named by `name_bytes` zeros, and `extra` bytes past its padding.
  const auto empty_double = [](std::uint32_t name_bytes, std::uint32_t extra) {
    std::string body = words32({6, 8, 6, 0}) + words32({5, 8, 0, 0}) + words32({1, name_bytes}) +
                       std::string((name_bytes + 7) / 8 * 8, '\0') + words32({9, 0}) + std::string(extra, '\0');
    return matrix_element(body);
  };
  // The 1 x 1 complex double z = 1 + 0i, with or without its imaginary part.
  const auto complex_one = [](bool imaginary) {
    const double one = 1.0, zero = 0.0;
    std::string body = words32({6, 8, 6 | 0x800u, 0}) + words32({5, 8, 1, 1}) + words32({0x00010001u, 'z'}) +
                       words32({9, 8}) + std::string(reinterpret_cast<const char*>(&one), 8);
    if (imaginary) body += words32({9, 8}) + std::string(reinterpret_cast<const char*>(&zero), 8);
    return matrix_element(body);
  };
  // A 1 x 3 char array of miUTF16 data holding `data_bytes` bytes.
  const auto utf16_text = [](std::uint32_t data_bytes) {
    std::string body = words32({6, 8, 4, 0}) + words32({5, 8, 1, 3}) + words32({0x00010001u, 't'}) +
                       words32({17, data_bytes}) + std::string((data_bytes + 7) / 8 * 8, 'a');
    return matrix_element(body);
  };
  const auto file_of = [&](const std::string& content) {
    const std::string file = path("hostile.mat");
    std::ofstream(file, std::ios::binary | std::ios::trunc) << content;
    return file;
  };
  const std::string big = deflated(empty_double(40u << 20, 0));  // inflates to 40 MiB
  for (const auto& [content, words] : std::vector<std::pair<std::string, std::string>>{
           {header + words32({0x00040005u, 7}) + c, "the element at byte 128, a variable, is of data type 5, not miMATRIX"},
           {header + empty_double(1, 4) + c, "has 60 bytes, not a multiple of 8"},
           {header + complex_one(false) + c, "has 1 elements but its imaginary data holds 0"},
           {header + utf16_text(3) + c, "has 3 elements but its data holds 1"},
           {header + big + big + c, "inflate to more than 64 MiB in all"}}) {
    const std::string file = file_of(content);
    const std::string error = testing::input_error_of([&] { read_table(file); });
    EXPECT_NE(error.find(file), std::string::npos) << words << ": " << error;
    EXPECT_NE(error.find(words), std::string::npos) << words << ": " << error;
  }
  // The same pieces within bounds read: C after an aligned empty array, a
  // sound complex array and a compressed element.
  const ControllerTable expected = read_table(sound);
  for (const std::string& content : {header + empty_double(1, 0) + c, header + complex_one(true) + c, header + utf16_text(6) + c,
                                     header + deflated(empty_double(1u << 20, 0)) + c}) {
    const ControllerTable t = read_table(file_of(content));
    EXPECT_EQ(t.speeds(), expected.speeds());
    EXPECT_EQ(t.push_off(), expected.push_off());
  }
}

// MATLAB's -v7.3 files are HDF5 after a 512-byte header. HDF5's reader
// overran its buffers on a fuzzed one (tests/fuzz/regressions/
// mat-hdf5-overlap.mat, found in minutes), so ipwalk refuses 7.3 files,
// sound or damaged, before HDF5 sees them, and says how to resave them.
TEST_F(MatFiles, Version73FilesAreRefusedBeforeHdf5ReadsThem) {
  const std::string v5 = path("v5.mat"), v73 = path("v73.mat");
  write_mat(v5, ten_nodes(1.2786711852544423));
  {
    mat_t* in = Mat_Open(v5.c_str(), MAT_ACC_RDONLY);
    ASSERT_NE(in, nullptr);
    matvar_t* c = Mat_VarRead(in, "C");
    ASSERT_NE(c, nullptr);
    mat_t* out = Mat_CreateVer(v73.c_str(), nullptr, MAT_FT_MAT73);
    ASSERT_NE(out, nullptr);
    EXPECT_EQ(Mat_VarWrite(out, c, MAT_COMPRESSION_NONE), 0);
    Mat_VarFree(c);
    Mat_Close(out);
    Mat_Close(in);
  }
  EXPECT_EQ(read_table(v5).speeds().size(), 10u);
  for (const std::string& file : {v73, testing::source_path("tests/fuzz/regressions/mat-hdf5-overlap.mat")}) {
    try {
      read_table(file);
      ADD_FAILURE() << "read the 7.3 file " << file;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(file + ": a MATLAB 7.3 (HDF5) file"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("'-v7'"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace ipwalk
