// Images (PNG, compositions, text) and the headless renderer on the default face (level 0).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/render/image.hpp>
#include <sabiom/render/render.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/rig.hpp>
#include <string>
#include <vector>

#include "dynamics_util.hpp"
#include "test_util.hpp"

namespace sabiom {
namespace {

using test::contains;
using test::expect_error;
using test::fresh_tmp_dir;

Image pattern_image(int w, int h) {
  Image img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      img.at(x, y) = {static_cast<std::uint8_t>(x * 7 + y), static_cast<std::uint8_t>(y * 11),
                      static_cast<std::uint8_t>((x * y) & 255),
                      static_cast<std::uint8_t>(255 - ((x + y) & 127))};
  return img;
}

// ---------------------------------------------------------------------------------------------
// Images

TEST(RenderImage, PngRoundTripIsExact) {
  const Image img = pattern_image(37, 23);
  const auto path = fresh_tmp_dir() / "pattern.png";
  write_png(path.string(), img);
  const Image back = read_png(path.string());
  EXPECT_EQ(back.width(), 37);
  EXPECT_EQ(back.height(), 23);
  EXPECT_TRUE(back == img);
  const Image mem = decode_png(encode_png(img));
  EXPECT_TRUE(mem == img);
  // The file starts with the PNG signature.
  EXPECT_EQ(test::read_file(path).substr(1, 3), "PNG");
}

TEST(RenderImage, PngErrorsNameTheFile) {
  const auto dir = fresh_tmp_dir();
  const std::string bad_out = (dir / "no_such_folder" / "x.png").string();
  expect_error([&] { write_png(bad_out, pattern_image(4, 4)); }, {bad_out, "cannot open"});
  const std::string missing = (dir / "missing.png").string();
  expect_error([&] { (void)read_png(missing); }, {missing});
  const auto text = dir / "not_a_png.png";
  test::write_file(text, "this is not a PNG file at all");
  expect_error([&] { (void)read_png(text.string()); }, {text.string(), "not a valid PNG"});
  expect_error([&] { (void)decode_png({1, 2, 3}, "blob"); }, {"blob"});
  expect_error([&] { Image(-1, 3); }, {"-1x3"});
}

TEST(RenderImage, CropAndCompose) {
  const Image a = pattern_image(10, 6), b = pattern_image(4, 8);
  const Image c = crop(a, 2, 1, 5, 3);
  ASSERT_EQ(c.width(), 5);
  ASSERT_EQ(c.height(), 3);
  EXPECT_EQ(c.at(0, 0), a.at(2, 1));
  EXPECT_EQ(c.at(4, 2), a.at(6, 3));
  EXPECT_EQ(crop(a, 8, 4, 10, 10).width(), 2);  // clipped to the image
  EXPECT_TRUE(crop(a, 20, 0, 3, 3).empty());

  const Rgba bg = {1, 2, 3, 255};
  const Image h = hstack({a, b}, 2, bg);
  EXPECT_EQ(h.width(), 2 + 10 + 2 + 4 + 2);
  EXPECT_EQ(h.height(), 2 + 8 + 2);
  EXPECT_EQ(h.at(0, 0), bg);
  EXPECT_EQ(h.at(14, 2), b.at(0, 0));  // b's cell starts at x = 14, b fills its height
  const Image v = vstack({a, b}, 0, bg);
  EXPECT_EQ(v.width(), 10);
  EXPECT_EQ(v.height(), 14);
  const Image g = grid({a, a, a}, 2, 1, bg);
  EXPECT_EQ(g.width(), 1 + 10 + 1 + 10 + 1);
  EXPECT_EQ(g.height(), 1 + 6 + 1 + 6 + 1);
  EXPECT_EQ(g.at(20, 12), bg);  // the empty fourth cell
  const Image r = resize(a, 5, 3);
  EXPECT_EQ(r.width(), 5);
  EXPECT_EQ(r.height(), 3);
  const Image p = pad(a, 3, bg);
  EXPECT_EQ(p.width(), 16);
  EXPECT_EQ(p.at(3, 3), a.at(0, 0));
}

TEST(RenderImage, TextDrawsInsideItsBox) {
  const TextSize one = text_size("mm 2.5", 1), two = text_size("mm 2.5", 2);
  EXPECT_EQ(two.width, 2 * one.width);
  EXPECT_EQ(two.height, 2 * one.height);
  EXPECT_GT(text_size("a\nb", 1).height, one.height);
  const Rgba white = {255, 255, 255, 255}, ink = {0, 0, 0, 255};
  Image img(80, 30, white);
  draw_text(img, 5, 6, "Joy 0-9", ink, 2);
  const TextSize ts = text_size("Joy 0-9", 2);
  int inside = 0, outside = 0;
  for (int y = 0; y < img.height(); ++y)
    for (int x = 0; x < img.width(); ++x) {
      if (img.at(x, y) != ink) continue;
      const bool in = x >= 5 && y >= 6 && x < 5 + ts.width && y < 6 + ts.height;
      (in ? inside : outside)++;
    }
  EXPECT_GT(inside, 60);
  EXPECT_EQ(outside, 0);
  // Different strings draw differently (the glyph table is not blank).
  Image a(40, 12, white), b(40, 12, white);
  draw_text(a, 0, 0, "361", ink);
  draw_text(b, 0, 0, "368", ink);
  EXPECT_FALSE(a == b);
  const Image t = titled(img, "joy", 2);
  EXPECT_GT(t.height(), img.height());
}

// ---------------------------------------------------------------------------------------------
// The renderer

struct FaceFixture {
  std::shared_ptr<const Tissue> tissue = test::face_tissue(0);
  Rig rig = default_rig(*tissue);
  Eigen::VectorXd rest = rest_positions(*tissue);
};
const FaceFixture& face() {
  static const FaceFixture f;
  return f;
}

bool is_background(Rgba p, Rgba bg = {255, 255, 255, 255}) {
  return std::abs(p.r - bg.r) + std::abs(p.g - bg.g) + std::abs(p.b - bg.b) < 6;
}

struct Mask {
  int w = 0, h = 0;
  std::vector<std::uint8_t> on;
  int count = 0, x0 = 1 << 30, x1 = -1, y0 = 1 << 30, y1 = -1;
};
Mask silhouette(const Image& img) {
  Mask m;
  m.w = img.width();
  m.h = img.height();
  m.on.resize(static_cast<std::size_t>(m.w) * m.h);
  for (int y = 0; y < m.h; ++y)
    for (int x = 0; x < m.w; ++x) {
      const bool on = !is_background(img.at(x, y));
      m.on[static_cast<std::size_t>(y) * m.w + x] = on;
      if (!on) continue;
      ++m.count;
      m.x0 = std::min(m.x0, x);
      m.x1 = std::max(m.x1, x);
      m.y0 = std::min(m.y0, y);
      m.y1 = std::max(m.y1, y);
    }
  return m;
}

bool skin_like(Rgba p) { return p.r > 120 && p.r > p.g + 15 && p.g > p.b && p.r - p.b > 30; }

RenderOptions small(View view, int size = 256) {
  RenderOptions o;
  o.width = o.height = size;
  o.view = view;
  return o;
}

TEST(Render, FrontalViewShowsTheFaceSilhouette) {
  const auto& f = face();
  const Image img = render_view(*f.tissue, f.rest, nullptr, nullptr, nullptr, small(View::Frontal));
  ASSERT_EQ(img.width(), 256);
  ASSERT_EQ(img.height(), 256);
  for (auto [x, y] : {std::pair{0, 0}, {255, 0}, {0, 255}, {255, 255}})
    EXPECT_TRUE(is_background(img.at(x, y))) << "corner " << x << "," << y;
  const Rgba centre = img.at(128, 128);
  EXPECT_TRUE(skin_like(centre)) << int(centre.r) << "," << int(centre.g) << "," << int(centre.b);
  const Mask m = silhouette(img);
  const double fraction = static_cast<double>(m.count) / (256 * 256);
  EXPECT_GT(fraction, 0.35);
  EXPECT_LT(fraction, 0.8);
  // Fitted with a margin: the face spans most of the height, touching no border.
  EXPECT_GT(m.y1 - m.y0, 0.8 * 256);
  EXPECT_GT(m.x0, 0);
  EXPECT_GT(m.y0, 0);
  EXPECT_LT(m.x1, 255);
  EXPECT_LT(m.y1, 255);
  // Face pixels are lit smoothly: no holes (background pixels) inside the silhouette's rows.
  int holes = 0;
  for (int y = m.y0 + 20; y < m.y1 - 20; ++y) {
    int first = -1, last = -1;
    for (int x = 0; x < 256; ++x)
      if (m.on[y * 256 + x]) {
        if (first < 0) first = x;
        last = x;
      }
    for (int x = first; x <= last; ++x) holes += m.on[y * 256 + x] ? 0 : 1;
  }
  EXPECT_EQ(holes, 0);
  // The nose tip (landmark 1) projects near the image's centre line, onto the face.
  const Camera cam = view_camera(*f.tissue, View::Frontal, 1.0);
  const Vec3 nose = cam.project(f.tissue->rest[1], 256, 256);
  EXPECT_NEAR(nose.x(), 128, 10);
  EXPECT_TRUE(m.on[static_cast<int>(nose.y()) * 256 + static_cast<int>(nose.x())]);
}

TEST(Render, LateralViewsDifferAndAreNarrower) {
  const auto& f = face();
  const Image front =
      render_view(*f.tissue, f.rest, nullptr, nullptr, nullptr, small(View::Frontal));
  const Image left = render_view(*f.tissue, f.rest, nullptr, nullptr, nullptr, small(View::Left));
  const Image right = render_view(*f.tissue, f.rest, nullptr, nullptr, nullptr, small(View::Right));
  const Mask mf = silhouette(front), ml = silhouette(left), mr = silhouette(right);
  EXPECT_LT(ml.count, 0.85 * mf.count);
  EXPECT_LT(ml.x1 - ml.x0, 0.85 * (mf.x1 - mf.x0));
  int differ = 0, mirror_differ = 0;
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 256; ++x) {
      differ += mf.on[y * 256 + x] != ml.on[y * 256 + x];
      mirror_differ += ml.on[y * 256 + x] != mr.on[y * 256 + (255 - x)];
    }
  EXPECT_GT(differ, 0.15 * 256 * 256);
  // The left and right profiles are near mirror images (the face is near symmetric).
  EXPECT_LT(mirror_differ, 0.2 * ml.count);
  // The subject's left profile looks to the image's left: the nose tip is left of the middle.
  const Camera cam = view_camera(*f.tissue, View::Left, 1.0);
  const Vec3 nose = cam.project(f.tissue->rest[1], 256, 256);
  EXPECT_LT(nose.x(), 0.5 * (ml.x0 + ml.x1));
  EXPECT_TRUE(ml.on[static_cast<int>(nose.y()) * 256 + static_cast<int>(nose.x())]);
}

TEST(Render, MouthViewFramesTheMouthCorners) {
  const auto& f = face();
  const Camera cam = view_camera(*f.tissue, View::Mouth, 1.0);
  const Vec3 a = cam.project(f.tissue->rest[61], 256, 256);
  const Vec3 b = cam.project(f.tissue->rest[291], 256, 256);
  EXPECT_GT(std::abs(b.x() - a.x()), 0.5 * 256);
  for (const Vec3& p : {a, b}) {
    EXPECT_GT(p.x(), 0);
    EXPECT_LT(p.x(), 256);
  }
  EXPECT_GT(b.x(), a.x());  // the subject's left corner (291) on the image's right
  const Image img = render_view(*f.tissue, f.rest, nullptr, nullptr, nullptr, small(View::Mouth));
  // A close-up: skin all over, lips closed (no background showing through the mouth).
  const Mask m = silhouette(img);
  EXPECT_GT(m.count, 0.9 * 256 * 256);
  const Vec3 mid = cam.project(0.5 * (f.tissue->rest[13] + f.tissue->rest[14]), 256, 256);
  for (int dx = -40; dx <= 40; dx += 4)
    EXPECT_FALSE(is_background(img.at(static_cast<int>(mid.x()) + dx, static_cast<int>(mid.y()))));
}

// Colour-map position of an unlit pixel: the nearest of 256 samples.
double colour_map_value(ColourMap map, Rgba p) {
  static const auto table = [] {
    std::array<std::vector<Rgba>, 2> t;
    for (ColourMap m : {ColourMap::Viridis, ColourMap::Inferno})
      for (int i = 0; i < 256; ++i) t[static_cast<int>(m)].push_back(colour_map(m, i / 255.0));
    return t;
  }();
  const auto& samples = table[static_cast<int>(map)];
  int best = 1 << 30, i_best = 0;
  for (int i = 0; i < 256; ++i) {
    const Rgba c = samples[i];
    const int d = (c.r - p.r) * (c.r - p.r) + (c.g - p.g) * (c.g - p.g) + (c.b - p.b) * (c.b - p.b);
    if (d < best) {
      best = d;
      i_best = i;
    }
  }
  return i_best / 255.0;
}

// The mean colour-map value of the face pixels within `radius` of p.
double mean_value(const Image& img, ColourMap map, const Vec3& p, double radius) {
  double sum = 0;
  int n = 0;
  for (int y = static_cast<int>(p.y() - radius); y <= p.y() + radius; ++y)
    for (int x = static_cast<int>(p.x() - radius); x <= p.x() + radius; ++x) {
      if (!img.contains(x, y) || std::hypot(x - p.x(), y - p.y()) > radius) continue;
      if (is_background(img.at(x, y))) continue;
      sum += colour_map_value(map, img.at(x, y));
      ++n;
    }
  return n > 0 ? sum / n : 0.0;
}

TEST(Render, HeatMapIsHottestAtTheMouthCorners) {
  const auto& f = face();
  const Tissue& t = *f.tissue;
  // A smile-like synthetic field: the corners (61, 291) pulled up and out by 3 mm, falling off
  // over 12 mm.
  Eigen::VectorXd x = f.rest;
  for (int corner : {61, 291}) {
    const Vec3 c = t.rest[corner];
    const Vec3 dir = Vec3(c.x() > 0 ? 1 : -1, 1.2, 0).normalized();
    for (int i = 0; i < t.num_nodes(); ++i) {
      const double r = (t.rest[i] - c).norm();
      x.segment<3>(3 * i) += 3e-3 * std::exp(-r * r / (2 * 12e-3 * 12e-3)) * dir;
    }
  }
  const std::vector<double> d = skin_displacement_mm(t, x, f.rest);
  const int hottest = static_cast<int>(std::max_element(d.begin(), d.end()) - d.begin());
  EXPECT_LT(std::min((t.rest[hottest] - t.rest[61]).norm(), (t.rest[hottest] - t.rest[291]).norm()),
            3e-3);
  RenderOptions o = small(View::Frontal);
  o.heatmap = true;
  o.lighting = false;
  o.colour_bar = false;
  o.heat_max_mm = 3;
  const Image img = render_view(t, x, &f.rest, nullptr, nullptr, o);
  const Camera cam = view_camera(t, View::Frontal, 1.0);
  const Vec3 p61 = cam.project(t.rest[61], 256, 256), p291 = cam.project(t.rest[291], 256, 256);
  const Vec3 pn = cam.project(t.rest[1], 256, 256), pf = cam.project(t.rest[9], 256, 256);
  auto value = [&](const Vec3& p) {
    return colour_map_value(o.colour_map, img.at(static_cast<int>(p.x()), static_cast<int>(p.y())));
  };
  EXPECT_GT(value(p61), 0.75);
  EXPECT_GT(value(p291), 0.75);
  EXPECT_LT(value(pn), 0.3);  // nose tip
  EXPECT_LT(value(pf), 0.1);  // glabella
  // The hottest pixels of the image lie at the corners.
  double best = -1;
  int bx = 0, by = 0;
  for (int y = 0; y < 256; ++y)
    for (int xx = 0; xx < 256; ++xx) {
      if (is_background(img.at(xx, y))) continue;
      const double v = colour_map_value(o.colour_map, img.at(xx, y));
      if (v > best) {
        best = v;
        bx = xx;
        by = y;
      }
    }
  const double to_corner =
      std::min(std::hypot(bx - p61.x(), by - p61.y()), std::hypot(bx - p291.x(), by - p291.y()));
  EXPECT_LT(to_corner, 0.06 * 256) << "hottest pixel at " << bx << "," << by;
  // With the colour bar the image keeps its size and the bar holds the map's top colour.
  o.colour_bar = true;
  o.lighting = true;
  const Image bar = render_view(t, x, &f.rest, nullptr, nullptr, o);
  EXPECT_EQ(bar.width(), 256);
  bool top_colour = false;
  const Rgba top = colour_map(o.colour_map, 1.0);
  for (int y = 0; y < 256 && !top_colour; ++y)
    for (int xx = 200; xx < 256; ++xx)
      if (std::abs(bar.at(xx, y).r - top.r) + std::abs(bar.at(xx, y).g - top.g) +
              std::abs(bar.at(xx, y).b - top.b) <
          10)
        top_colour = true;
  EXPECT_TRUE(top_colour);
}

TEST(Render, JoyHeatMapIsHottestNearTheMouthCorners) {
  if (test::sanitizer_build())
    GTEST_SKIP() << "the static solve is slow under the sanitizers (the synthetic heat map test "
                    "covers the renderer)";
  const auto& f = face();
  const Tissue& t = *f.tissue;
  const Expression joy = load_expression(find_expression("joy"));
  const Timeline timeline(f.rig, joy);
  DynamicsOptions opt;
  opt.integrator = Integrator::Static;
  opt.newton_tolerance_n = 1e-3;
  opt.newton_max_iterations = 20;
  auto model = f.rig.model(f.tissue, opt);
  Simulator sim(model);
  State state = rest_state(*model);
  const std::vector<double> act = timeline.at(timeline.last_key_s());
  (void)solve_static_ramped(sim, state, make_controls(f.rig, act), 4);
  RenderOptions o = small(View::Frontal);
  o.heatmap = true;
  o.lighting = false;
  o.colour_bar = false;
  const Image img = render_view(t, state.x, &f.rest, nullptr, nullptr, o);
  const Camera cam = view_camera(t, View::Frontal, 1.0);
  const double r = 0.03 * 256;
  const double left = mean_value(img, o.colour_map, cam.project(t.rest[291], 256, 256), r);
  const double right = mean_value(img, o.colour_map, cam.project(t.rest[61], 256, 256), r);
  const double nose = mean_value(img, o.colour_map, cam.project(t.rest[1], 256, 256), r);
  const double brow = mean_value(img, o.colour_map, cam.project(t.rest[9], 256, 256), r);
  const double chin = mean_value(img, o.colour_map, cam.project(t.rest[152], 256, 256), r);
  const Mask m = silhouette(img);
  double face_sum = 0;
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 256; ++x)
      if (m.on[y * 256 + x]) face_sum += colour_map_value(o.colour_map, img.at(x, y));
  const double face_mean = face_sum / m.count;
  for (double corner : {left, right}) {
    EXPECT_GT(corner, 0.3);
    EXPECT_GT(corner, 2.5 * face_mean);
    EXPECT_GT(corner, 3 * std::max({nose, brow, chin}));
  }
  EXPECT_NEAR(left, right, 0.25);  // joy is symmetric
}

TEST(Render, LayersCutAwayShowBone) {
  const auto& f = face();
  RenderOptions o = small(View::Frontal);
  const Image skin = render_view(*f.tissue, f.rest, nullptr, &f.rig, nullptr, o);
  o.layers = parse_layers("skin,fascia,bone");
  const Image layered = render_view(*f.tissue, f.rest, nullptr, &f.rig, nullptr, o);
  // The skin is cut away on the image's right: its outer band shows bone (pale, not skin-red).
  auto pale_share = [](const Image& img, int x0, int x1) {
    int face_px = 0, pale = 0;
    for (int y = 40; y < 216; ++y)
      for (int x = x0; x < x1; ++x) {
        const Rgba p = img.at(x, y);
        if (is_background(p)) continue;
        ++face_px;
        pale += (p.r - p.b) < 40;
      }
    return face_px > 0 ? static_cast<double>(pale) / face_px : 0.0;
  };
  EXPECT_LT(pale_share(skin, 200, 250), 0.05);
  EXPECT_GT(pale_share(layered, 200, 250), 0.5);
  EXPECT_LT(pale_share(layered, 10, 110), 0.05);  // the other half is skin
}

TEST(Render, MusclesAreColouredByActivation) {
  const auto& f = face();
  std::vector<double> act(f.rig.muscles.size(), 0.0);
  act[f.rig.find("zygomaticus_major.L")] = 1.0;
  RenderOptions o = small(View::Frontal);
  o.layers = parse_layers("skin,muscles");
  const Image img = render_view(*f.tissue, f.rest, nullptr, &f.rig, &act, o);
  auto red = [&](int x0, int x1) {
    int n = 0;
    for (int y = 0; y < 256; ++y)
      for (int x = x0; x < x1; ++x) {
        const Rgba p = img.at(x, y);
        n += p.r > 150 && p.g < 110 && p.b < 110;
      }
    return n;
  };
  // The subject's left is the image's right in the frontal view.
  EXPECT_GT(red(128, 256), 40);
  EXPECT_EQ(red(0, 128), 0);
  EXPECT_EQ(activation_colour(0.0).r < activation_colour(0.0).b, true);  // grey-blue at rest
  EXPECT_GT(activation_colour(1.0).r, 200);
}

TEST(Render, RepeatedRendersReuseTheContextAndAreDeterministic) {
  const auto& f = face();
  RenderOptions o = small(View::Frontal, 128);
  o.wireframe = true;
  const Image a = render_view(*f.tissue, f.rest, nullptr, nullptr, nullptr, o);
  o.width = 96;
  o.height = 64;
  const Image b = render_view(*f.tissue, f.rest, nullptr, nullptr, nullptr, o);
  EXPECT_EQ(b.width(), 96);
  EXPECT_EQ(b.height(), 64);
  o.width = o.height = 128;
  const Image c = render_view(*f.tissue, f.rest, nullptr, nullptr, nullptr, o);
  EXPECT_TRUE(a == c);
  EXPECT_FALSE(shared_offscreen_renderer().device().empty());
}

TEST(Render, GridOfPanelsWithTitles) {
  const auto& f = face();
  RenderOptions o = small(View::Frontal, 128);
  o.heatmap = true;
  Eigen::VectorXd moved = f.rest;
  for (int i = 0; i < f.tissue->num_nodes(); ++i) moved[3 * i + 1] += 1e-3 * f.tissue->rest[i].x();
  const std::vector<RenderPanel> panels = {{"neutral", &f.rest}, {"moved", &moved}};
  const Image g = render_grid(*f.tissue, panels, &f.rest, nullptr, o, 2);
  EXPECT_GT(g.width(), 2 * 128);
  EXPECT_GT(g.height(), 128);
  const Image single = render_grid(*f.tissue, {panels[0]}, &f.rest, nullptr, o, 2);
  EXPECT_LT(single.width(), g.width());
}

TEST(Render, ErrorsNameTheProblem) {
  const auto& f = face();
  expect_error([] { (void)parse_view("top"); }, {"top", "frontal"});
  expect_error([] { (void)parse_layers("skin,teeth"); }, {"teeth"});
  expect_error([] { (void)parse_cutaway("half"); }, {"half"});
  expect_error([] { (void)parse_colour_map("jet"); }, {"jet"});
  const Eigen::VectorXd wrong = Eigen::VectorXd::Zero(9);
  expect_error(
      [&] { (void)render_view(*f.tissue, wrong, nullptr, nullptr, nullptr, small(View::Frontal)); },
      {"9", "coordinates"});
  RenderOptions heat = small(View::Frontal);
  heat.heatmap = true;
  expect_error([&] { (void)render_view(*f.tissue, f.rest, nullptr, nullptr, nullptr, heat); },
               {"reference"});
  RenderOptions tiny = small(View::Frontal, 4);
  expect_error([&] { (void)render_view(*f.tissue, f.rest, nullptr, nullptr, nullptr, tiny); },
               {"4x4"});
  EXPECT_DOUBLE_EQ(nice_ceiling(3.2), 4);
  EXPECT_DOUBLE_EQ(nice_ceiling(2.1), 2.5);
  EXPECT_DOUBLE_EQ(nice_ceiling(0.7), 0.8);
  EXPECT_DOUBLE_EQ(nice_ceiling(8.5), 10);
  EXPECT_DOUBLE_EQ(nice_ceiling(0), 1);
}

// ---------------------------------------------------------------------------------------------
// The command line

TEST(RenderCli, WritesAPng) {
  const auto dir = fresh_tmp_dir();
  const std::string out = (dir / "x.png").string();
  const auto r = test::run_command(test::cli("render --out " + test::shell_quote(out)));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  const Image img = read_png(out);
  EXPECT_EQ(img.width(), 640);
  EXPECT_EQ(img.height(), 640);
  EXPECT_TRUE(skin_like(img.at(320, 320)));
  const std::string out2 = (dir / "side.png").string();
  const auto r2 =
      test::run_command(test::cli("render --quiet --subdivide 0 --view left --size 200x150 "
                                  "--layers skin,fascia,bone --wireframe --out " +
                                  test::shell_quote(out2)));
  ASSERT_EQ(r2.exit_code, 0) << r2.output();
  const Image side = read_png(out2);
  EXPECT_EQ(side.width(), 200);
  EXPECT_EQ(side.height(), 150);
}

TEST(RenderCli, ExpressionApexWithHeatMap) {
  const auto dir = fresh_tmp_dir();
  const std::string out = (dir / "joy.png").string();
  const auto r = test::run_command(
      test::cli("render --quiet --subdivide 0 --expression joy --compare --heatmap --size 200x200 "
                "--tolerance 1e-3 --max-iterations 20 --out " +
                test::shell_quote(out)));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  const Image img = read_png(out);
  EXPECT_GT(img.width(), 400);  // two panels and the colour bar
}

TEST(RenderCli, BadArgumentsGiveErrors) {
  const auto dir = fresh_tmp_dir();
  const std::string bad = (dir / "missing" / "x.png").string();
  auto r =
      test::run_command(test::cli("render --quiet --subdivide 0 --out " + test::shell_quote(bad)));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, bad)) << r.err;
  r = test::run_command(
      test::cli("render --view top --out " + test::shell_quote((dir / "a.png").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "top")) << r.err;
  r = test::run_command(
      test::cli("render --size 12x12 --out " + test::shell_quote((dir / "a.png").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "--size")) << r.err;
  r = test::run_command(test::cli("render --out " + test::shell_quote((dir / "a.jpg").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "a.jpg")) << r.err;
}

}  // namespace
}  // namespace sabiom
