// Files that model files name (glTF buffer / image uris, PLY TextureFile): confined to the model's folder on disk,
// refused altogether for bytes from the network (core/file_access.hpp, HARDENING.md "Paths").
//
// Every escape below points at a real file that would load: a copy of the model's own buffer or texture outside
// its folder, so that a refusal can only come from the rule, never from a file that happens to be missing.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <future>

#include "core/file_access.hpp"
#include "core/model_io.hpp"
#include "test_util.hpp"

namespace hvs {
namespace {
namespace fs = std::filesystem;
using test::data;
using ::testing::HasSubstr;
using ::testing::Not;

const std::string kBox = "gltf_samples/BoxTextured/glTF/";

/// tmp/models/BoxTextured.gltf (its .bin and .png beside it) and copies of both in tmp/outside/.
struct BoxFolders {
  test::TempDir tmp;
  std::string models = tmp.file("models"), outside = tmp.file("outside");
  BoxFolders() {
    fs::create_directories(models);
    fs::create_directories(outside);
    for (const char* f : {"BoxTextured.gltf", "BoxTextured0.bin", "CesiumLogoFlat.png"}) {
      test::write_bytes(models + "/" + f, test::read_bytes(data(kBox + f)));
      test::write_bytes(outside + "/" + f, test::read_bytes(data(kBox + f)));
    }
  }
  /// models/<name>: BoxTextured.gltf with the buffer's (or the image's) uri replaced.
  std::string with_buffer_uri(const std::string& name, const std::string& uri) const {
    test::write_replaced(data(kBox + "BoxTextured.gltf"), models + "/" + name, "\"BoxTextured0.bin\"",
                         "\"" + uri + "\"");
    return models + "/" + name;
  }
  std::string with_image_uri(const std::string& name, const std::string& uri) const {
    test::write_replaced(data(kBox + "BoxTextured.gltf"), models + "/" + name, "\"CesiumLogoFlat.png\"",
                         "\"" + uri + "\"");
    return models + "/" + name;
  }
};

TEST(FileAccess, PercentDecodingAndSchemes) {
  EXPECT_EQ(percent_decode("%2e%2e/x%2Fy"), "../x/y");
  EXPECT_EQ(percent_decode("a%zzb%"), "a%zzb%");
  EXPECT_EQ(percent_decode("%41%4"), "A%4");
  EXPECT_TRUE(has_uri_scheme("file:///etc/passwd"));
  EXPECT_TRUE(has_uri_scheme("http://example.com/x.bin"));
  EXPECT_TRUE(has_uri_scheme("data:application/octet-stream;base64,AAAA"));
  EXPECT_FALSE(has_uri_scheme("dir/file:name.bin"));  // ':' after a '/': a file name
  EXPECT_FALSE(has_uri_scheme("1abc:x"));             // a scheme starts with a letter
  EXPECT_FALSE(has_uri_scheme("plain.bin"));
}

TEST(FileAccess, TheUnmodifiedSeparateFilesLoad) {
  BoxFolders f;
  Result<Model> m = load_gltf(f.models + "/BoxTextured.gltf");
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_EQ(m->vertex_count(), 24u);
  EXPECT_FALSE(m->texture.data.empty());
  // And the shared sample in place, as the loader tests read it.
  EXPECT_TRUE(load_gltf(data(kBox + "BoxTextured.gltf")).ok());
}

TEST(FileAccess, ExternalUrisThatLeaveTheFolderAreRefusedNamingTheField) {
  BoxFolders f;
  const std::string abs_outside = fs::canonical(f.outside).string() + "/BoxTextured0.bin";
  struct Case {
    std::string uri, why;
  };
  const std::vector<Case> cases = {
      {"../outside/BoxTextured0.bin", "leads out of the model's folder"},
      {"sub/../../outside/BoxTextured0.bin", "leads out of the model's folder"},
      {"%2e%2e/outside/BoxTextured0.bin", "leads out of the model's folder"},
      {"..%2Foutside%2FBoxTextured0.bin", "leads out of the model's folder"},
      {abs_outside, "is an absolute path"},
      {"/etc/passwd", "is an absolute path"},
      {"file://" + abs_outside, "is a URI with a scheme (file:)"},
      {"http://127.0.0.1:1/x.bin", "is a URI with a scheme (http:)"},
  };
  for (const Case& c : cases) {
    const std::string path = f.with_buffer_uri("evil.gltf", c.uri);
    Result<Model> m = load_gltf(path);
    ASSERT_FALSE(m.ok()) << c.uri;
    EXPECT_THAT(m.message(), HasSubstr(path + ": buffers[0].uri: ")) << m.message();
    EXPECT_THAT(m.message(), HasSubstr(c.why)) << m.message();
    // Never a resolved server path: not the outside folder, whatever the uri said.
    if (c.uri.find(f.outside) == std::string::npos) {
      EXPECT_THAT(m.message(), Not(HasSubstr(fs::canonical(f.outside).string()))) << m.message();
    }
  }
  // The same for an image.
  const std::string img = f.with_image_uri("evil_image.gltf", "../outside/CesiumLogoFlat.png");
  Result<Model> m = load_gltf(img);
  ASSERT_FALSE(m.ok());
  EXPECT_THAT(m.message(), HasSubstr(img + ": images[0].uri: '../outside/CesiumLogoFlat.png' leads out"));
}

TEST(FileAccess, SymlinksOutOfTheFolderAreRefusedAndInsideOnesFollowed) {
  BoxFolders f;
  fs::create_symlink(f.outside + "/BoxTextured0.bin", f.models + "/link_out.bin");
  fs::create_directory_symlink(f.outside, f.models + "/dir_out");
  for (const char* uri : {"link_out.bin", "dir_out/BoxTextured0.bin"}) {
    Result<Model> m = load_gltf(f.with_buffer_uri("evil.gltf", uri));
    ASSERT_FALSE(m.ok()) << uri;
    EXPECT_THAT(m.message(), HasSubstr("buffers[0].uri: '" + std::string(uri) +
                                       "' leads out of the model's folder (through a symbolic link)"));
  }
  // A symlink that stays inside, and a file in a subfolder, are fine.
  fs::create_directories(f.models + "/sub");
  test::write_bytes(f.models + "/sub/box.bin", test::read_bytes(data(kBox + "BoxTextured0.bin")));
  fs::create_symlink("sub/box.bin", f.models + "/link_in.bin");
  for (const char* uri : {"link_in.bin", "sub/box.bin", "sub/../BoxTextured0.bin", "sub%2Fbox.bin"}) {
    Result<Model> m = load_gltf(f.with_buffer_uri("fine.gltf", uri));
    EXPECT_TRUE(m.ok()) << uri << ": " << m.message();
  }
}

TEST(FileAccess, FifosDevicesAndFoldersAreRefusedWithoutBlocking) {
  BoxFolders f;
  ASSERT_EQ(::mkfifo((f.models + "/fifo.bin").c_str(), 0600), 0);
  fs::create_directories(f.models + "/folder.bin");
  // A FIFO with no writer would block an open() for ever: the load must come back on its own.
  auto pending = std::async(std::launch::async, [&] { return load_gltf(f.with_buffer_uri("fifo.gltf", "fifo.bin")); });
  ASSERT_EQ(pending.wait_for(std::chrono::seconds(20)), std::future_status::ready) << "the loader blocked on a FIFO";
  Result<Model> m = pending.get();
  ASSERT_FALSE(m.ok());
  EXPECT_THAT(m.message(), HasSubstr("buffers[0].uri: 'fifo.bin' is not a regular file"));
  m = load_gltf(f.with_buffer_uri("folder.gltf", "folder.bin"));
  ASSERT_FALSE(m.ok());
  EXPECT_THAT(m.message(), HasSubstr("'folder.bin' is a folder"));
  // The model file itself as a FIFO, or a device, is refused the same way.
  ASSERT_EQ(::mkfifo((f.models + "/obj_000001.glb").c_str(), 0600), 0);
  auto model_fifo = std::async(std::launch::async, [&] { return load_gltf(f.models + "/obj_000001.glb"); });
  ASSERT_EQ(model_fifo.wait_for(std::chrono::seconds(20)), std::future_status::ready);
  EXPECT_THAT(model_fifo.get().message(), HasSubstr("is not a regular file"));
  EXPECT_THAT(load_gltf("/dev/zero").message(), HasSubstr("is not a regular file"));
}

TEST(FileAccess, BytesFromTheNetworkMustBeSelfContained) {
  BoxFolders f;
  // The same .gltf text as bytes: its external buffer is refused, naming the field and nothing of the server.
  const std::string text = test::read_bytes(f.models + "/BoxTextured.gltf");
  Result<Model> m = load_model_bytes(text, "gltf", "upload");
  ASSERT_FALSE(m.ok());
  EXPECT_THAT(m.message(), HasSubstr("upload: buffers[0].uri: names an external file"));
  EXPECT_THAT(m.message(), HasSubstr("self-contained"));
  EXPECT_THAT(m.message(), Not(HasSubstr("BoxTextured0.bin")));
  // The embedded variants (data: URIs, GLB chunk) load from bytes.
  for (const char* rel : {"BoxTextured/glTF-Embedded/BoxTextured.gltf", "BoxTextured/glTF-Binary/BoxTextured.glb"}) {
    const std::string p = data("gltf_samples/" + std::string(rel));
    Result<Model> ok = load_model_bytes(test::read_bytes(p), p.substr(p.size() - 4) == ".glb" ? "glb" : "gltf", "upload");
    ASSERT_TRUE(ok.ok()) << rel << ": " << ok.message();
    EXPECT_EQ(ok->vertex_count(), 24u);
    EXPECT_FALSE(ok->texture.data.empty());
  }
  // An unknown data: media type is a clear error too, not a file lookup.
  std::string webp = test::read_bytes(data("gltf_samples/BoxTextured/glTF-Embedded/BoxTextured.gltf"));
  const size_t at = webp.find("data:image/png;base64,");
  ASSERT_NE(at, std::string::npos);
  webp.replace(at, 22, "data:image/webp;base64,");
  m = load_model_bytes(webp, "gltf", "upload");
  ASSERT_FALSE(m.ok());
  EXPECT_THAT(m.message(), HasSubstr("upload: images[0].uri: a data: URI of a media type the loader does not decode"));
}

TEST(FileAccess, PlyTextureFileIsConfinedLikeAGltfUri) {
  test::TempDir tmp;
  fs::create_directories(tmp.file("models"));
  const std::string png = test::read_bytes(data(kBox + "CesiumLogoFlat.png"));
  test::write_bytes(tmp.file("secret.png"), png);
  test::write_bytes(tmp.file("models/tex.png"), png);
  auto ply = [&](const std::string& texture) {
    return "ply\nformat ascii 1.0\ncomment TextureFile " + texture +
           "\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
           "property float texture_u\nproperty float texture_v\nelement face 1\n"
           "property list uchar int vertex_indices\nend_header\n0 0 0 0 0\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n";
  };
  test::write_bytes(tmp.file("models/fine.ply"), ply("tex.png"));
  Result<Model> m = load_ply(tmp.file("models/fine.ply"));
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_FALSE(m->texture.data.empty());
  for (const std::string& tex : {std::string("../secret.png"), tmp.file("secret.png")}) {
    test::write_bytes(tmp.file("models/evil.ply"), ply(tex));
    m = load_ply(tmp.file("models/evil.ply"));
    ASSERT_FALSE(m.ok()) << tex;
    EXPECT_THAT(m.message(), HasSubstr("evil.ply: comment TextureFile: '" + tex + "'"));
  }
  // From bytes: refused outright, and the same file without texture coordinates (nothing maps it) still loads.
  m = load_model_bytes(ply("tex.png"), "ply", "upload");
  ASSERT_FALSE(m.ok());
  EXPECT_THAT(m.message(), HasSubstr("upload: comment TextureFile: names an external file"));
  std::string no_uv = "ply\nformat ascii 1.0\ncomment TextureFile /etc/passwd\nelement vertex 3\nproperty float x\n"
                      "property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                      "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  EXPECT_TRUE(load_model_bytes(no_uv, "ply", "upload").ok());
}

}  // namespace
}  // namespace hvs
