// Tests for expressions: the timeline format, interpolation, the built-in files, direct
// activations and the errors of malformed files.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <sabiom/rig/expression.hpp>
#include <string>

#include "dynamics_util.hpp"
#include "test_util.hpp"

namespace sabiom {
namespace {

using test::expect_error;

const Rig& rig0() {
  static const Rig rig = default_rig(*test::face_tissue(0));
  return rig;
}

TEST(Expression, SmoothstepBetweenKeysAndHoldAfter) {
  const Expression e = parse_expression(
      R"({"name": "t", "activations": {"zygomaticus_major.L": [[0.2, 0.0], [0.6, 0.8]]}})",
      "t.json");
  ASSERT_EQ(e.tracks.size(), 1u);
  const Track& tr = e.tracks[0];
  EXPECT_EQ(e.interpolation, Interpolation::Smoothstep);
  EXPECT_DOUBLE_EQ(tr.at(0.0, e.interpolation), 0.0);  // the first key's value before it
  EXPECT_DOUBLE_EQ(tr.at(0.2, e.interpolation), 0.0);
  EXPECT_NEAR(tr.at(0.4, e.interpolation), 0.4, 1e-12);  // half way: smoothstep(0.5) = 0.5
  const double u = 0.25, s = u * u * (3 - 2 * u);
  EXPECT_NEAR(tr.at(0.3, e.interpolation), 0.8 * s, 1e-12);
  EXPECT_NEAR(tr.at(0.3, Interpolation::Linear), 0.8 * u, 1e-12);
  EXPECT_DOUBLE_EQ(tr.at(0.3, Interpolation::Step), 0.0);
  EXPECT_DOUBLE_EQ(tr.at(0.6, e.interpolation), 0.8);
  EXPECT_DOUBLE_EQ(tr.at(5.0, e.interpolation), 0.8);  // hold after the last key
  EXPECT_NEAR(e.duration_s, 1.1, 1e-12);               // last key + 0.5 s when not given
  // The rise is gradual: zero slope at the keys.
  EXPECT_LT(tr.at(0.21, e.interpolation), 0.01);
  EXPECT_GT(tr.at(0.59, e.interpolation), 0.79);
}

TEST(Expression, KeyObjectsConstantsAndOptions) {
  const Expression e = parse_expression(
      R"({"name": "x", "description": "d", "duration_s": 2, "interpolation": "linear",
          "activations": {"risorius": 0.25,
                          "mentalis.R": [{"t_s": 0, "activation": 0}, {"t_s": 1, "activation": 1}]}})",
      "x.json");
  EXPECT_EQ(e.name, "x");
  EXPECT_EQ(e.description, "d");
  EXPECT_DOUBLE_EQ(e.duration_s, 2);
  EXPECT_EQ(e.interpolation, Interpolation::Linear);
  const Timeline tl(rig0(), e);
  const std::vector<double> a = tl.at(0.5);
  EXPECT_DOUBLE_EQ(a[rig0().find("risorius.L")], 0.25);
  EXPECT_DOUBLE_EQ(a[rig0().find("risorius.R")], 0.25);
  EXPECT_DOUBLE_EQ(a[rig0().find("mentalis.R")], 0.5);
  EXPECT_DOUBLE_EQ(a[rig0().find("mentalis.L")], 0.0);
  EXPECT_DOUBLE_EQ(tl.last_key_s(), 1.0);
}

TEST(Expression, BuiltInExpressionsBindToTheDefaultRig) {
  const std::vector<std::string> names = builtin_expressions();
  for (const char* n : {"neutral", "joy", "sadness", "disgust", "kiss"}) {
    EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
    const Expression e = load_expression(find_expression(n));
    EXPECT_EQ(e.name, n);
    EXPECT_FALSE(e.description.empty()) << n;
    const Timeline tl(rig0(), e);
    const std::vector<double> a = tl.at(e.duration_s);
    ASSERT_EQ(a.size(), rig0().muscles.size());
    double sum = 0;
    for (double v : a) {
      EXPECT_GE(v, 0.0);
      EXPECT_LE(v, 1.0);
      sum += v;
    }
    if (std::string(n) == "neutral") {
      EXPECT_EQ(sum, 0.0);
    } else {
      EXPECT_GT(sum, 0.0) << n;
      // gradual rise: nothing at t = 0
      for (double v : tl.at(0.0)) EXPECT_EQ(v, 0.0) << n;
    }
  }
  // joy is mainly zygomaticus major; disgust is asymmetric; kiss is orbicularis oris.
  const Rig& r = rig0();
  const auto joy = Timeline(r, load_expression(find_expression("joy"))).at(10);
  for (std::size_t k = 0; k < joy.size(); ++k)
    EXPECT_LE(joy[k], joy[r.find("zygomaticus_major.L")]) << r.muscles[k].name;
  const auto dis = Timeline(r, load_expression(find_expression("disgust"))).at(10);
  EXPECT_GT(dis[r.find("levator_labii_superioris.L")], 0);
  EXPECT_EQ(dis[r.find("levator_labii_superioris.R")], 0);
  EXPECT_GT(dis[r.find("zygomaticus_minor.L")], dis[r.find("zygomaticus_minor.R")]);
  EXPECT_GT(dis[r.find("zygomaticus_minor.R")], 0);
  EXPECT_GT(dis[r.find("levator_labii_superioris_alaeque_nasi.R")], 0);
  const auto kiss = Timeline(r, load_expression(find_expression("kiss"))).at(10);
  for (int k : r.resolve("orbicularis_oris")) {
    EXPECT_GT(kiss[k], 0.3);
    EXPECT_GT(kiss[k], kiss[r.find("mentalis.L")]) << "mainly orbicularis oris";
  }
}

TEST(Expression, FindByNameOrPath) {
  EXPECT_NE(find_expression("joy").find("expressions/joy.json"), std::string::npos);
  expect_error([] { (void)find_expression("grumpy"); },
               {"unknown expression 'grumpy'", "joy", "kiss"});
  expect_error([] { (void)find_expression("/no/such/file.json"); },
               {"/no/such/file.json", "not found"});
}

TEST(Expression, DirectActivationsReplaceTracks) {
  const Expression joy = load_expression(find_expression("joy"));
  Timeline tl(rig0(), joy);
  tl.set_constant(rig0(), "zygomaticus_major.L", 0.6);
  tl.set_constant(rig0(), "mentalis", 0.2);
  const auto a0 = tl.at(0.0), a1 = tl.at(10.0);
  const int zl = rig0().find("zygomaticus_major.L"), zr = rig0().find("zygomaticus_major.R");
  EXPECT_DOUBLE_EQ(a0[zl], 0.6);  // constant from t = 0
  EXPECT_DOUBLE_EQ(a1[zl], 0.6);
  EXPECT_DOUBLE_EQ(a0[zr], 0.0);  // the other side keeps joy's track
  EXPECT_GT(a1[zr], 0.5);
  EXPECT_DOUBLE_EQ(a1[rig0().find("mentalis.L")], 0.2);
  expect_error([&] { tl.set_constant(rig0(), "zygomaticus_major.L", 1.5); }, {"outside [0, 1]"});
  expect_error([&] { tl.set_constant(rig0(), "smile_muscle", 0.5); },
               {"--activate", "unknown muscle 'smile_muscle'"});
}

TEST(Expression, Assignments) {
  EXPECT_EQ(parse_assignment("zygomaticus_major.L=0.6", "--activate"),
            std::make_pair(std::string("zygomaticus_major.L"), 0.6));
  expect_error([] { (void)parse_assignment("zygomaticus_major.L", "--activate"); },
               {"--activate", "expected MUSCLE=VALUE"});
  expect_error([] { (void)parse_assignment("risorius.L=lots", "--weaken"); },
               {"--weaken", "'lots' is not a number"});
  expect_error([] { (void)parse_assignment("=0.3", "--weaken"); }, {"expected MUSCLE=VALUE"});
}

TEST(ExpressionFile, Errors) {
  expect_error([] { (void)parse_expression("{\"activations\": {", "broken.json"); },
               {"broken.json", "not valid JSON"});
  expect_error([] { (void)parse_expression(R"({"name": "x"})", "noact.json"); },
               {"noact.json", "missing field 'activations'"});
  expect_error(
      [] {
        (void)parse_expression(R"({"activations": {"risorius.L": [[0, 0], [0.5, 1.3]]}})",
                               "range.json");
      },
      {"range.json", "muscle 'risorius.L'", "key 1", "activation 1.3 outside [0, 1]"});
  expect_error(
      [] {
        (void)parse_expression(R"({"activations": {"risorius.L": [[0.5, 0], [0.2, 1]]}})",
                               "order.json");
      },
      {"order.json", "times must not decrease"});
  expect_error(
      [] { (void)parse_expression(R"({"activations": {"risorius.L": [[0.5]]}})", "shape.json"); },
      {"shape.json", "key 0", "expected [t_s, activation]"});
  expect_error(
      [] { (void)parse_expression(R"({"activations": {"risorius.L": "high"}})", "type.json"); },
      {"type.json", "muscle 'risorius.L'", "expected a list"});
  expect_error(
      [] {
        (void)parse_expression(R"({"interpolation": "cubic", "activations": {}})", "interp.json");
      },
      {"interp.json", "interpolation", "smoothstep, linear or step"});
  expect_error([] { (void)parse_expression(R"({"activation": {}})", "typo.json"); },
               {"typo.json", "unknown field 'activation'"});
  expect_error(
      [] { (void)parse_expression(R"({"duration_s": -1, "activations": {}})", "dur.json"); },
      {"dur.json", "duration_s", "must be > 0"});
  expect_error([] { (void)load_expression("/no/such/expression.json"); },
               {"/no/such/expression.json", "cannot open"});
}

TEST(ExpressionFile, UnknownMuscleOnBinding) {
  const Expression e = parse_expression(
      R"({"activations": {"zygomaticus_major.L": 0.5, "nasalis": [[0, 0], [1, 0.5]]}})",
      "unknown.json");
  expect_error([&] { (void)Timeline(rig0(), e); }, {"unknown.json", "unknown muscle 'nasalis'"});
}

}  // namespace
}  // namespace sabiom
