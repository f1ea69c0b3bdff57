// The readers' plausibility limits, and the inputs the fuzz targets (fuzz/) found: each gives
// one exact error naming the file, the field or vertex and the value (and, under the sanitizer
// build, no sanitizer report). The inputs are in tests/data/fuzz/TARGET/, where scripts/fuzz.sh
// also runs them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <sabiom/analysis/photo.hpp>
#include <sabiom/core/error.hpp>
#include <sabiom/io/export.hpp>
#include <sabiom/io/face_io.hpp>
#include <sabiom/io/mediapipe.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <sabiom/render/image.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/rig.hpp>
#include <sabiom/tissue/face.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace sabiom {
namespace {

namespace fs = std::filesystem;
using test::error_of;

std::string input(const std::string& name) {
  return (fs::path(SABIOM_SOURCE_DIR) / "tests/data/fuzz" / name).string();
}

// A landmark file naming vertex 0 (for faces that are not of MediaPipe's topology), in `dir`.
std::string landmark_file(const fs::path& dir = test::fresh_tmp_dir()) {
  const std::string path = (dir / "landmarks.json").string();
  test::write_file(path, R"({"forehead": 0})");
  return path;
}

// --- Faces: coordinates and size

TEST(InputLimits, ObjCoordinateBeyondIntIsRefusedNamingTheVertex) {
  // The case of issue 21: x = -2147483649 was accepted and overflowed the tissue's grid cells.
  const std::string path = input("obj/coordinate_beyond_int.obj");
  EXPECT_EQ(error_of([&] { (void)load_face(path, landmark_file()); }),
            path +
                ": vertex 3: coordinate x = -2.14748e+09 m lies beyond +-10 m (after --scale 1; "
                "give the factor from the file's units to metres, e.g. 0.01 for centimetres, "
                "0.001 for millimetres)");
}

TEST(InputLimits, CoordinateLimitAppliesAfterScale) {
  // 2000 file units: 20 m with --scale 0.01, a 10 cm face with --scale 5e-5.
  const fs::path dir = test::fresh_tmp_dir();
  const std::string path = (dir / "units.obj").string();
  test::write_file(path, "v 0 0 0\nv 2000 0 0\nv 0 2000 0\nf 1 2 3\n");
  const std::string landmarks = landmark_file(dir);
  EXPECT_EQ(error_of([&] { (void)load_face(path, landmarks, 0.01); }),
            path +
                ": vertex 1: coordinate x = 20 m lies beyond +-10 m (after --scale 0.01; give "
                "the factor from the file's units to metres, e.g. 0.01 for centimetres, 0.001 "
                "for millimetres)");
  EXPECT_NO_THROW((void)load_face(path, landmarks, 5e-5));
}

TEST(InputLimits, FaceOverOneMetreAcrossIsRefused) {
  const std::string path = input("obj/face_3m_across.obj");
  const std::string landmarks = landmark_file();
  EXPECT_EQ(error_of([&] { (void)load_face(path, landmarks); }),
            path +
                ": the face is 3 m across (its bounding box's largest side), not a face's "
                "0.05 m to 1 m (after --scale 1; give the factor from the file's units to "
                "metres, e.g. 0.01 for centimetres, 0.001 for millimetres)");
  EXPECT_NO_THROW((void)load_face(path, landmarks, 0.1));
}

TEST(InputLimits, MediaPipeFaceInWrongUnitsIsRefused) {
  // The canonical face (about 15 cm across) written in metres, read with --scale 0.01.
  const std::string path = (test::fresh_tmp_dir() / "canonical.obj").string();
  write_obj(path, test::canonical_mesh());
  const std::string msg = error_of([&] { (void)load_face(path, "", 0.01); });
  EXPECT_TRUE(test::contains(msg, path + ": the face is 0.00")) << msg;
  EXPECT_TRUE(test::contains(msg,
                             " m across (its bounding box's largest side), not a face's 0.05 "
                             "m to 1 m (after --scale 0.01;"))
      << msg;
}

TEST(InputLimits, TissueGridTakesAnyCoordinate) {
  // The border refuses such faces; the tissue builder's hash grid must still not overflow when
  // handed one directly (a programmatic face): it ends in an error, not undefined behaviour.
  TriMesh mesh = test::canonical_mesh();
  mesh.positions[10].x() = -2147483649.0;
  const Face face = mediapipe_face(mesh, "far vertex");
  const std::string msg = error_of([&] { (void)build_tissue(face, TissueOptions{}); });
  EXPECT_EQ(msg,
            "far vertex: cannot build fold-free tissue surfaces (the face is too sharply curved "
            "for its tissue depth) near vertices 10 108 109 151 337");
}

// --- Counts and chunk lengths

TEST(InputLimits, PlyHeaderWithTwoToThe31VerticesIsRefused) {
  const std::string path = input("ply/vertex_count_2pow31.ply");
  EXPECT_EQ(error_of([&] { (void)load_mesh(path); }),
            path +
                ": PLY header announces 2147483648 vertices, more than the 2147483647 a mesh "
                "can hold");
}

TEST(InputLimits, GlbChunkLongerThanTheFileIsRefused) {
  const std::string path = input("gltf/json_chunk_past_end.glb");
  EXPECT_EQ(error_of([&] { (void)load_mesh(path); }),
            path +
                ": truncated GLB JSON chunk: 1048576 bytes from byte 20, the file's length "
                "is 47");
}

TEST(InputLimits, Pc2CountsBeyondTwoToThe64AreRefused) {
  const std::string path = input("pc2/counts_beyond_2pow64.pc2");
  EXPECT_EQ(error_of([&] { (void)read_pc2(path); }),
            path +
                ": PC2 file has 44 bytes, its header (2147483647 points, 2147483647 samples) "
                "needs more than 2^64");
}

// --- PNG: chunks longer than the file

TEST(InputLimits, PngChunkPastTheEndIsRefusedBeforeLibpngAllocatesIt) {
  // Found by fuzz_png (its 10-minute run): libpng allocated a chunk's announced length before
  // reading it, 2 GB and 2 s under ASan for these 49 and 45 bytes.
  const std::string ztxt = input("png/ztxt_chunk_of_1.7_gb.png");
  EXPECT_EQ(error_of([&] { (void)read_png(ztxt); }),
            ztxt +
                ": PNG chunk 'zTXt' at byte 33 is 1749635924 bytes long, past the end of the "
                "data (49 bytes)");
  const std::string itxt = test::read_file(input("png/itxt_chunk_of_1.9_gb.png"));
  EXPECT_EQ(error_of([&] {
              (void)decode_png(std::vector<std::uint8_t>(itxt.begin(), itxt.end()), "itxt");
            }),
            "itxt: PNG chunk 'iTXt' at byte 33 is 1934772034 bytes long, past the end of the data "
            "(45 bytes)");
}

// --- Photographs: the size their header announces, checked before dlib allocates it

TEST(InputLimits, BmpAnnouncingTooManyPixelsIsRefused) {
  // Found by fuzz_photo: dlib allocated what the header said (368 TB here; std::bad_alloc in a
  // release build, and a header a little smaller takes all memory).
  const std::string path = input("photo/bmp_header_19m_by_6m_pixels.bmp");
  EXPECT_EQ(error_of([&] { (void)load_photo(path); }),
            path +
                ": its header announces an image of 19250704 x 6381568 pixels, more than a "
                "photograph's 32768 a side and 100 megapixels");
}

TEST(InputLimits, BmpWithNegativeWidthIsRefused) {
  // Found by fuzz_photo next: dlib reads the width unsigned, -240 as 4294967056 (12 GB).
  const std::string path = input("photo/bmp_negative_width.bmp");
  EXPECT_EQ(error_of([&] { (void)load_photo(path); }),
            path +
                ": its header announces an image of 4294967056 x 1 pixels, more than a "
                "photograph's 32768 a side and 100 megapixels");
}

TEST(InputLimits, JpegFrameAfterGarbageIsFound) {
  // Found by fuzz_photo's 10-minute run: libjpeg skips the bytes before a marker, and found a
  // frame of 21580 x 26211 pixels (1.7 GB) that the header check, reading segment by segment, had
  // missed.
  const std::string path = input("photo/jpeg_frame_after_garbage_565_mp.jpg");
  EXPECT_EQ(error_of([&] { (void)load_photo(path); }),
            path +
                ": its header announces an image of 21580 x 26211 pixels, more than a "
                "photograph's 32768 a side and 100 megapixels");
}

TEST(InputLimits, PngAndJpegAnnouncingTooManyPixelsAreRefused) {
  const fs::path dir = test::fresh_tmp_dir();
  // A valid PNG whose IHDR is changed to 40000 x 3000 (120 megapixels; each side allowed).
  std::vector<std::uint8_t> png = encode_png(Image(2, 2, {1, 2, 3, 255}));
  const std::uint8_t size[8] = {0, 0, 0x9c, 0x40, 0, 0, 0x0b, 0xb8};
  std::copy(size, size + 8, png.begin() + 16);
  const std::string png_path = (dir / "big.png").string();
  test::write_file(png_path, std::string(png.begin(), png.end()));
  EXPECT_EQ(error_of([&] { (void)load_photo(png_path); }),
            png_path +
                ": its header announces an image of 40000 x 3000 pixels, more than a "
                "photograph's 32768 a side and 100 megapixels");
  // A JPEG's start: SOI, an APP0 segment, then a baseline frame (SOF0) of 65535 x 65535.
  const std::string jpeg = std::string(
      "\xFF\xD8\xFF\xE0\x00\x10JFIF\x00\x01\x01\x00\x00\x01\x00\x01"
      "\x00\x00\xFF\xC0\x00\x11\x08\xFF\xFF\xFF\xFF\x03",
      30);
  const std::string jpeg_path = (dir / "big.jpg").string();
  test::write_file(jpeg_path, jpeg);
  EXPECT_EQ(error_of([&] { (void)load_photo(jpeg_path); }),
            jpeg_path +
                ": its header announces an image of 65535 x 65535 pixels, more than a "
                "photograph's 32768 a side and 100 megapixels");
}

// --- JSON: nesting and numbers

TEST(InputLimits, GltfNestedBeyondTheDepthLimitIsRefused) {
  const std::string path = input("gltf/deep_extras.gltf");
  EXPECT_EQ(error_of([&] { (void)load_mesh(path); }),
            path + ": JSON nested deeper than 64 levels (at byte 99)");
}

TEST(InputLimits, LandmarksNestedBeyondTheDepthLimitAreRefused) {
  const std::string path = input("landmarks/deep_nesting.json");
  EXPECT_EQ(error_of([&] { (void)load_landmarks(path, 468); }),
            path + ": JSON nested deeper than 64 levels (at byte 75)");
}

TEST(InputLimits, RigNestedBeyondTheDepthLimitIsRefused) {
  const std::string path = input("rig/deep_nesting.json");
  EXPECT_EQ(error_of([&] { (void)load_rig_spec(path); }),
            path + ": JSON nested deeper than 64 levels (at byte 72)");
}

TEST(InputLimits, JsonDepthLimitSkipsStrings) {
  // Brackets inside strings (and escaped quotes) are text, not nesting.
  std::string text = R"({"activations": {"a": 0.5}, "notes": ")";
  text.append(100, '[');
  text += R"(\"{{{"})";
  EXPECT_NO_THROW((void)parse_expression(text, "strings.json"));
}

TEST(InputLimits, ExpressionNumberBeyondDoubleIsAFileError) {
  // Found by fuzz_expression: nlohmann's out_of_range escaped the reader, which caught only
  // parse errors, and ended the program.
  const std::string path = input("expression/number_overflow.json");
  EXPECT_EQ(error_of([&] { (void)load_expression(path); }),
            path +
                ": not valid JSON: [json.exception.out_of_range.406] number overflow parsing "
                "'1e3080'");
}

TEST(InputLimits, RigNumberBeyondDoubleIsAFileError) {
  // The same hole in the rig reader.
  const std::string path = input("rig/number_overflow.json");
  EXPECT_EQ(error_of([&] { (void)load_rig_spec(path); }),
            path +
                ": not valid JSON: [json.exception.out_of_range.406] number overflow parsing "
                "'1e3080'");
}

}  // namespace
}  // namespace sabiom
