#include "test_util.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <fstream>
#include <sstream>

namespace hvs::test {

std::string data(const std::string& rel) { return std::string(HVS_SHARED_DATA) + "/" + rel; }

TempDir::TempDir() {
  static std::atomic<int> counter{0};
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "hvs";
  for (char& c : name)
    if (c == '/') c = '_';
  path_ = (std::filesystem::temp_directory_path() /
           ("hvs_core_" + name + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++)))
              .string();
  std::filesystem::remove_all(path_);
  std::filesystem::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in.good()) << "cannot read " << path;
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(out.good()) << "cannot write " << path;
}

void write_truncated(const std::string& src, const std::string& dst, double fraction) {
  const std::string b = read_bytes(src);
  write_bytes(dst, b.substr(0, static_cast<size_t>(static_cast<double>(b.size()) * fraction)));
}

void write_replaced(const std::string& src, const std::string& dst, const std::string& from, const std::string& to) {
  std::string b = read_bytes(src);
  const size_t at = b.find(from);
  ASSERT_NE(at, std::string::npos) << "'" << from << "' not found in " << src;
  b.replace(at, from.size(), to);
  write_bytes(dst, b);
}

}  // namespace hvs::test
