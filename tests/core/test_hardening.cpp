// Limits by construction and the inputs the fuzzers found (fuzz/regressions/): every size that comes from a
// file is bounded before allocation, by a named limit the error message names.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "core/bop.hpp"
#include "core/model_io.hpp"
#include "tests/core/test_util.hpp"

namespace hvs {
namespace {
using ::testing::HasSubstr;

void put_be32(std::string& s, uint32_t v) {
  for (int k = 3; k >= 0; --k) s.push_back(static_cast<char>((v >> (8 * k)) & 255));
}

/// A PNG signature and IHDR chunk only (what the size check reads); the CRC is not checked there.
std::string png_header(uint32_t w, uint32_t h) {
  std::string s("\x89PNG\r\n\x1a\n", 8);
  put_be32(s, 13);
  s += "IHDR";
  put_be32(s, w);
  put_be32(s, h);
  s += std::string("\x10\x00\x00\x00\x00", 5);  // 16-bit grey
  put_be32(s, 0);
  return s;
}

TEST(CoreHardening, ImageSizesAreCheckedOnTheHeaderBeforeDecoding) {
  // One side too large, then too many pixels in all, from a 33-byte header.
  EXPECT_THAT(decode_depth_image(png_header(16385, 1), 1.0, "d.png").message(),
              HasSubstr("d.png: image is 16385x1, larger than 16384 px per side or 67108864 px in all "
                        "(ImageLimits::max_side, max_pixels)"));
  EXPECT_THAT(decode_color_image(png_header(10000, 10000), "c.png").message(), HasSubstr("image is 10000x10000"));
  ImageLimits small;
  small.max_side = 4;
  EXPECT_THAT(decode_color_image(png_header(5, 4), "c.png", small).message(),
              HasSubstr("image is 5x4, larger than 4 px per side"));
  small.max_file_bytes = 10;
  EXPECT_THAT(decode_color_image(png_header(1, 1), "c.png", small).message(),
              HasSubstr("image file is 33 bytes, more than the limit of 10 (ImageLimits::max_file_bytes)"));
  // Headers that are not there or are cut short.
  EXPECT_THAT(decode_color_image("GIF89a......", "x.gif").message(),
              HasSubstr("x.gif: cannot decode the image (not a PNG, JPEG or TIFF file)"));
  EXPECT_THAT(decode_color_image("", "empty.png").message(), HasSubstr("not a PNG, JPEG or TIFF file"));
  EXPECT_THAT(decode_depth_image(png_header(4, 4).substr(0, 20), 1.0, "t.png").message(),
              HasSubstr("t.png: cannot decode the image (corrupt PNG header)"));
  EXPECT_THAT(decode_color_image(std::string("\xff\xd8\xff\xd9", 4), "j.jpg").message(),
              HasSubstr("j.jpg: cannot decode the image (corrupt JPEG header)"));
  EXPECT_THAT(decode_color_image(std::string("II*\0\x08\0\0\0\0\0", 10), "t.tif").message(),
              HasSubstr("t.tif: cannot decode the image (corrupt TIFF header)"));
  // A header that passes and data that does not.
  EXPECT_THAT(decode_depth_image(png_header(4, 4), 1.0, "d.png").message(),
              HasSubstr("d.png: cannot decode the image (unsupported or corrupt file)"));
  EXPECT_THAT(decode_depth_image(png_header(4, 4), 0.0, "d.png").message(),
              HasSubstr("d.png: depth_scale must be finite and > 0"));
}

TEST(CoreHardening, InMemoryDecodersMatchTheFileReaders) {
  test::TempDir dir;
  DepthImage d(7, 5, 0.f);
  for (size_t i = 0; i < d.data.size(); ++i) d.data[i] = 0.001f * static_cast<float>(i);
  ASSERT_TRUE(write_depth_png(dir.file("d.png"), d, 1.0).ok());
  const std::string bytes = test::read_bytes(dir.file("d.png"));
  Result<DepthImage> mem = decode_depth_image(bytes, 1.0, "d");
  Result<DepthImage> file = read_depth_png(dir.file("d.png"), 1.0);
  ASSERT_TRUE(mem.ok()) << mem.message();
  ASSERT_TRUE(file.ok()) << file.message();
  EXPECT_EQ(mem->width, 7);
  EXPECT_TRUE(mem->data == file->data);
  EXPECT_TRUE(decode_color_image(bytes, "d").ok());  // a 16-bit grey image is a valid colour image
  ColorImage c(3, 2, Rgb8{10, 20, 30});
  ASSERT_TRUE(write_color_png(dir.file("c.png"), c).ok());
  Result<ColorImage> cm = decode_color_image(test::read_bytes(dir.file("c.png")), "c");
  ASSERT_TRUE(cm.ok()) << cm.message();
  EXPECT_TRUE(cm->data == c.data);
  EXPECT_THAT(decode_depth_image(test::read_bytes(dir.file("c.png")), 1.0, "c").message(),
              HasSubstr("c: depth image must be a 16-bit single-channel PNG, but it is 8-bit 3-channel"));
}

TEST(CoreHardening, GltfTextureSizeIsBoundedOnTheHeader) {
  // A 57-byte PNG (signature, IHDR, IEND) that claims 9000 x 9000 RGB: stb_image would allocate 243 MB (it
  // refuses only images of more than 2^30 bytes itself).
  test::TempDir dir;
  test::write_bytes(dir.file("big.gltf"),
                    R"({"asset":{"version":"2.0"},"images":[{"uri":"data:image/png;base64,)"
                    R"(iVBORw0KGgoAAAANSUhEUgAAIygAACMoCAIAAADit+XtAAAAAElFTkSuQmCC"}]})");
  EXPECT_THAT(load_gltf(dir.file("big.gltf")).message(),
              HasSubstr("image 0 is 9000x9000, more than the limit of 67108864 pixels "
                        "(ModelLoadOptions::max_texture_pixels)"));
  ModelLoadOptions o;
  o.max_file_bytes = 16;
  EXPECT_THAT(load_gltf(dir.file("big.gltf"), o).message(), HasSubstr("bytes, more than the limit of 16"));
}

/// A GLB: header, JSON chunk (padded with spaces), BIN chunk.
std::string glb(std::string json, const std::string& bin) {
  json.append((4 - json.size() % 4) % 4, ' ');
  std::string s;
  auto u32 = [&s](uint32_t v) { s.append(reinterpret_cast<const char*>(&v), 4); };
  s += "glTF";
  u32(2);
  u32(static_cast<uint32_t>(12 + 8 + json.size() + 8 + bin.size()));
  u32(static_cast<uint32_t>(json.size()));
  s += "JSON";
  s += json;
  u32(static_cast<uint32_t>(bin.size()));
  s += std::string("BIN\0", 4);
  s += bin;
  return s;
}

TEST(CoreHardening, GltfImageBufferViewOutsideItsBufferIsAnError) {
  // fuzz/regressions/fuzz_gltf/image_bufferview_past_buffer.glb: the image's bufferView runs 1944 bytes past its
  // 64-byte buffer; tinygltf handed those bytes to stb_image (a heap-buffer-overflow under ASan).
  test::TempDir dir;
  std::string bin;
  for (int i = 0; i < 8; ++i) bin += std::string("\x89PNG\r\n\x1a\n", 8);
  test::write_bytes(dir.file("img.glb"),
                    glb(R"({"asset":{"version":"2.0"},"buffers":[{"byteLength":64}],)"
                        R"("bufferViews":[{"buffer":0,"byteOffset":8,"byteLength":2000}],)"
                        R"("images":[{"bufferView":0,"mimeType":"image/png"}]})",
                        bin));
  EXPECT_THAT(load_gltf(dir.file("img.glb")).message(),
              HasSubstr("img.glb: cannot parse glTF: image 0: bufferView 0 (offset 8, length 2000) is out of bounds "
                        "of buffer 0 (64 bytes)"));
  EXPECT_EQ(test::read_bytes(dir.file("img.glb")),
            test::read_bytes(std::string(HVS_SOURCE_DIR) + "/fuzz/regressions/fuzz_gltf/image_bufferview_past_buffer.glb"));
}

TEST(CoreHardening, GltfUrisThatEscapeTheModelsFolderAreRefused) {
  // fuzz/regressions/fuzz_gltf/passwd_escape.gltf: issue 16's upload, a buffer uri of ../../../../../../etc/passwd
  // with the file's size as byteLength, which loaded /etc/passwd's bytes as vertices; secret_escape.glb: a GLB whose
  // buffer is ../secret.bin (fuzz_gltf.cpp lays out such a file with a marker value beside its input).
  const std::string dir = std::string(HVS_SOURCE_DIR) + "/fuzz/regressions/fuzz_gltf/";
  const std::string passwd = dir + "passwd_escape.gltf", secret = dir + "secret_escape.glb";
  EXPECT_EQ(load_gltf(passwd).message(),
            passwd + ": buffers[0].uri: '../../../../../../etc/passwd' leads out of the model's folder");
  EXPECT_EQ(load_gltf(secret).message(), secret + ": buffers[0].uri: '../secret.bin' leads out of the model's folder");
  for (const std::string& p : {passwd, secret}) {
    const std::string bytes = test::read_bytes(p);
    Result<Model> m = load_model_bytes(bytes, p.substr(p.size() - 3) == "glb" ? "glb" : "gltf", "upload");
    ASSERT_FALSE(m.ok());
    EXPECT_THAT(m.message(), HasSubstr("upload: buffers[0].uri: names an external file"));
    EXPECT_THAT(m.message(), ::testing::Not(HasSubstr("passwd")));
    EXPECT_THAT(m.message(), ::testing::Not(HasSubstr("secret")));
  }
}

TEST(CoreHardening, PlyVertexOrFaceElementDeclaredTwiceIsAnError) {
  // fuzz/regressions/fuzz_ply/duplicate_vertex_element.ply: the first vertex element was read with the second
  // one's property layout (a heap-buffer-overflow).
  const std::string reg = std::string(HVS_SOURCE_DIR) + "/fuzz/regressions/fuzz_ply/duplicate_vertex_element.ply";
  EXPECT_EQ(load_ply(reg).message(), reg + ": header line 9: element 'vertex' is declared twice");
  test::TempDir dir;
  test::write_bytes(dir.file("f.ply"),
                    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                    "element face 1\nproperty list uchar int vertex_indices\nelement face 1\n"
                    "property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n");
  EXPECT_THAT(load_ply(dir.file("f.ply")).message(), HasSubstr("header line 9: element 'face' is declared twice"));
}

TEST(CoreHardening, PlyElementWithoutPropertiesCostsNothingHoweverManyRecords) {
  // fuzz/regressions/fuzz_ply/element_without_properties_huge_count.ply (hand-made equivalent of the fuzz_ply
  // timeout): an element of 22,222,220,222 records without properties was skipped record by record.
  const std::string reg =
      std::string(HVS_SOURCE_DIR) + "/fuzz/regressions/fuzz_ply/element_without_properties_huge_count.ply";
  // Before the fix this call ran for minutes (a regression shows as the test's timeout).
  auto m = load_ply(reg);
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_EQ(m->vertex_count(), 3u);
  EXPECT_EQ(m->triangle_count(), 1u);
}

TEST(CoreHardening, PcdCompressedSizeIsBoundedByWhatLzfCanExpand) {
  // 100 points of 12 bytes = 1200 bytes claimed uncompressed; 4 compressed LZF bytes can give at most 352.
  std::string pcd =
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 100\nHEIGHT 1\nPOINTS 100\n"
      "DATA binary_compressed\n";
  const uint32_t csize = 4, usize = 1200;
  pcd.append(reinterpret_cast<const char*>(&csize), 4).append(reinterpret_cast<const char*>(&usize), 4);
  pcd += std::string(4, '\0');
  test::TempDir dir;
  test::write_bytes(dir.file("c.pcd"), pcd);
  EXPECT_THAT(load_pcd(dir.file("c.pcd")).message(),
              HasSubstr("c.pcd: binary_compressed data says 1200 uncompressed bytes, more than 4 compressed LZF bytes "
                        "can hold"));
}

TEST(CoreHardening, BopJsonIntegersOutsideTheirRangeAreErrorsNotWrapped) {
  test::TempDir dir;
  const std::string K = R"("cam_K": [500, 0, 320, 0, 500, 240, 0, 0, 1])";
  test::write_bytes(dir.file("cam.json"), "{\"3\": {" + K + R"(, "width": 4294967936, "height": 480}})");
  EXPECT_THAT(read_scene_camera(dir.file("cam.json")).message(),
              HasSubstr("cam.json: image 3: \"width\" and \"height\" must be in 1..16384 (Camera::kMaxSide), got "
                        "4294967936x480"));
  test::write_bytes(dir.file("cam.json"), "{\"3\": {" + K + R"(, "width": 640, "height": 0}})");
  EXPECT_THAT(read_scene_camera(dir.file("cam.json")).message(), HasSubstr("got 640x0"));
  test::write_bytes(dir.file("cam.json"), "{\"3\": {" + K + R"(, "width": 640, "height": 480}})");
  Result<std::map<int, BopCameraEntry>> ok = read_scene_camera(dir.file("cam.json"));
  ASSERT_TRUE(ok.ok()) << ok.message();
  EXPECT_EQ(ok->at(3).camera.width, 640);

  const std::string pose = R"("cam_R_m2c": [1, 0, 0, 0, 1, 0, 0, 0, 1], "cam_t_m2c": [0, 0, 500])";
  test::write_bytes(dir.file("gt.json"), "{\"3\": [{" + pose + R"(, "obj_id": 4294967301}]})");
  EXPECT_THAT(read_scene_gt(dir.file("gt.json")).message(),
              HasSubstr("gt.json: image 3 instance 0: \"obj_id\" is missing or not an integer in 0..999999999"));
  test::write_bytes(dir.file("gt.json"), "{\"3\": [{" + pose + R"(, "obj_id": -2}]})");
  EXPECT_THAT(read_scene_gt(dir.file("gt.json")).message(), HasSubstr("not an integer in 0..999999999"));
}

}  // namespace
}  // namespace hvs
