// `sabiom animate`: a simulation rendered into an MP4 and a GIF; bad output names are errors.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "test_util.hpp"

namespace sabiom {
namespace {

namespace fs = std::filesystem;
using test::cli;
using test::contains;
using test::read_file;
using test::run_command;
using test::shell_quote;

TEST(AnimateCli, WritesAnMp4AndAGifOfTheSimulation) {
  const fs::path dir = test::fresh_tmp_dir();
  const fs::path mp4 = dir / "movies" / "joy.mp4", gif = dir / "movies" / "joy.gif";
  const auto r =
      run_command(cli("animate --expression joy --subdivide 0 --size 96 --fps 10 "
                      "--duration 0.5 --dt 0.05 --heatmap --out " +
                      shell_quote(mp4.string()) + " --out " + shell_quote(gif.string())));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  EXPECT_TRUE(contains(r.out, "6 frames of 'joy'")) << r.out;
  const std::string m = read_file(mp4), g = read_file(gif);
  ASSERT_GT(m.size(), 500u);
  EXPECT_EQ(m.substr(4, 4), "ftyp") << "an MP4 (ISO base media) file";
  ASSERT_GT(g.size(), 500u);
  EXPECT_EQ(g.substr(0, 6), "GIF89a");
  EXPECT_EQ(static_cast<unsigned char>(g[6]), 96u) << "logical screen width";
  // One image descriptor (0x2C after a graphic control extension) per frame.
  std::size_t frames = 0;
  for (std::size_t p = g.find("\x21\xF9\x04"); p != std::string::npos;
       p = g.find("\x21\xF9\x04", p + 1))
    ++frames;
  EXPECT_EQ(frames, 6u);
}

TEST(AnimateCli, BadOutputsAndMusclesAreClearErrors) {
  const fs::path dir = test::fresh_tmp_dir();
  auto r = run_command(
      cli("animate --expression joy --subdivide 0 --out " + shell_quote((dir / "x.avi").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "x.avi")) << r.err;
  r = run_command(cli("animate --activate nosuch=0.5 --subdivide 0 --out " +
                      shell_quote((dir / "x.mp4").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "nosuch")) << r.err;
  r = run_command(cli("animate --activate zygomaticus_major.L=1.5 --subdivide 0 --out " +
                      shell_quote((dir / "x.mp4").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "outside [0, 1]")) << r.err;
}

}  // namespace
}  // namespace sabiom
