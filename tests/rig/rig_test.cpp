// Tests for the muscle rig: the default rig file, fitting by landmarks, mirroring, the node
// selection and weights, validation errors, paralysis and weakness.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <sabiom/rig/rig.hpp>
#include <set>
#include <string>

#include "dynamics_util.hpp"
#include "test_util.hpp"

namespace sabiom {
namespace {

using test::expect_error;
using test::face_tissue;

const Rig& default_rig_at(int level) {
  static std::map<int, Rig> cache;
  auto it = cache.find(level);
  if (it == cache.end()) it = cache.emplace(level, default_rig(*face_tissue(level))).first;
  return it->second;
}

const Face& rig_face() { return face_tissue(1)->face; }

// A minimal valid rig with one muscle, with `muscle_fields` spliced into the muscle object.
std::string one_muscle_rig(const std::string& muscle_fields) {
  return R"({"format": "sabiom-rig", "muscles": [{"name": "test_muscle", )" + muscle_fields + "}]}";
}
const char* kLinear =
    R"("kind": "linear", "side": "both", "origin": 123, "insertion": 61, "width_mm": 8.5,
       "thickness_mm": 3)";

TEST(Rig, DefaultRigHasTheLipMuscles) {
  const Rig& rig = default_rig_at(1);
  EXPECT_GE(rig.muscles.size(), 21u);
  for (const char* base :
       {"zygomaticus_major", "zygomaticus_minor", "levator_labii_superioris",
        "levator_labii_superioris_alaeque_nasi", "levator_anguli_oris", "risorius", "buccinator",
        "depressor_anguli_oris", "depressor_labii_inferioris", "mentalis"}) {
    for (const char* side : {".L", ".R"}) {
      const int k = rig.find(std::string(base) + side);
      ASSERT_GE(k, 0) << base << side;
      EXPECT_EQ(rig.muscles[k].kind, MuscleKind::Linear);
      EXPECT_EQ(rig.muscles[k].side, side[1] == 'L' ? Side::Left : Side::Right);
    }
  }
  const std::vector<int> oo = rig.resolve("orbicularis_oris");
  EXPECT_GE(oo.size(), 2u);
  for (int k : oo) EXPECT_EQ(rig.muscles[k].kind, MuscleKind::Sphincter);
  EXPECT_FALSE(rig.notes.empty());
}

TEST(Rig, ForceFromStressTimesCrossSection) {
  const Rig& rig = default_rig_at(1);
  const Muscle& zm = rig.muscles[rig.find("zygomaticus_major.R")];
  EXPECT_NEAR(zm.width_m, 8.5e-3, 1e-12);
  EXPECT_NEAR(zm.thickness_m, 3e-3, 1e-12);
  EXPECT_NEAR(zm.f_max_n, 250e3 * 8.5e-3 * 3e-3, 1e-9);  // 6.375 N
  for (const Muscle& m : rig.muscles) {
    EXPECT_GT(m.f_max_n, 0.2) << m.name;
    EXPECT_LT(m.f_max_n, 10) << m.name;
  }
}

TEST(Rig, OriginsOnTheBoneInsertionsOnTheSkin) {
  const Tissue& t = *face_tissue(1);
  const Rig& rig = default_rig_at(1);
  const Muscle& zm = rig.muscles[rig.find("zygomaticus_major.R")];
  ASSERT_EQ(zm.a_vertices, std::vector<int>{123});
  ASSERT_EQ(zm.b_vertices, std::vector<int>{61});
  EXPECT_LT((zm.a - t.rest[t.node(Surface::Bone, 123)]).norm(), 1e-12);
  EXPECT_LT((zm.b - t.rest[t.node(Surface::Skin, 61)]).norm(), 1e-12);
  const Muscle& zl = rig.muscles[rig.find("zygomaticus_major.L")];
  EXPECT_EQ(zl.a_vertices, std::vector<int>{352});
  EXPECT_EQ(zl.b_vertices, std::vector<int>{291});
}

TEST(Rig, MirrorVertices) {
  const Face& f = face_tissue(0)->face;
  EXPECT_EQ(mirror_vertex(f, 61), 291);
  EXPECT_EQ(mirror_vertex(f, 291), 61);
  EXPECT_EQ(mirror_vertex(f, 123), 352);
  EXPECT_EQ(mirror_vertex(f, 0), 0);  // midline
  EXPECT_EQ(mirror_vertex(f, 17), 17);
}

TEST(Rig, LeftIsTheMirrorOfRight) {
  const Rig& rig = default_rig_at(1);
  int pairs = 0;
  for (const Muscle& m : rig.muscles) {
    if (m.side != Side::Right) continue;
    const int k = rig.find(m.base + ".L");
    ASSERT_GE(k, 0) << m.name;
    const Muscle& l = rig.muscles[k];
    auto mirror = [](Vec3 p) { return Vec3(-p.x(), p.y(), p.z()); };
    // The landmarks mirror exactly; the tissue builder's bone surface is symmetric only to
    // about 0.1 mm here (more near the lips).
    EXPECT_LT((l.a - mirror(m.a)).norm(), 0.5e-3) << m.name;
    EXPECT_LT((l.b - mirror(m.b)).norm(), 0.5e-3) << m.name;
    for (std::size_t q = 0; q < m.a_vertices.size(); ++q)
      EXPECT_EQ(l.a_vertices[q], mirror_vertex(rig_face(), m.a_vertices[q])) << m.name;
    EXPECT_NEAR(l.f_max_n, m.f_max_n, 1e-12);
    EXPECT_LT(m.a.x(), 1e-9) << m.name << " should lie on the subject's right (-x)";
    ++pairs;
  }
  EXPECT_GE(pairs, 12);
}

TEST(Rig, SelectionAndWeights) {
  const Tissue& t = *face_tissue(1);
  const Rig& rig = default_rig_at(1);
  for (const Muscle& m : rig.muscles) {
    if (m.kind == MuscleKind::Jaw) continue;  // a channel without nodes
    const MuscleLoad& load = m.load;
    ASSERT_FALSE(load.nodes.empty()) << m.name;
    ASSERT_EQ(load.nodes.size(), load.weights.size());
    double sum = 0;
    std::set<int> unique;
    for (std::size_t q = 0; q < load.nodes.size(); ++q) {
      const int i = load.nodes[q];
      EXPECT_FALSE(t.fixed[i]) << m.name << " acts on a fixed node";
      if (m.kind == MuscleKind::Linear) {
        EXPECT_NE(i / t.n, static_cast<int>(Surface::Bone)) << m.name << " acts on bone";
      }
      EXPECT_GT(load.weights[q], 0);
      if (m.contours.empty()) {
        // inside the cylinder
        const Vec3 e = (m.b - m.a).normalized();
        const Vec3 r = t.rest[i] - m.a;
        EXPECT_LT((r - r.dot(e) * e).norm(), m.radius_m + 1e-12) << m.name;
      }
      sum += load.weights[q];
      unique.insert(i);
    }
    // Along contours the nodal (protrusion) share is `protrusion`; the rest is the fibres'
    // tension, shared equally among the paths (each contour on each surface).
    EXPECT_NEAR(sum, m.contours.empty() ? 1.0 : m.protrusion, 1e-9) << m.name;
    EXPECT_EQ(load.segments.empty(), m.contours.empty()) << m.name;
    std::set<int> surfaces;
    for (const auto& seg : load.segments) surfaces.insert(seg[0] / t.n);
    for (double w : load.segment_weights) {
      EXPECT_NEAR(w * static_cast<double>(m.contours.size() * surfaces.size()), 1 - m.protrusion,
                  1e-9)
          << m.name;
    }
    EXPECT_EQ(unique.size(), load.nodes.size()) << m.name;
    if (!load.toward_point) {
      ASSERT_EQ(load.directions.size(), load.nodes.size());
    }
  }
}

// The orbicularis oris quadrants are fibres along the lips: contours of adjacent skin vertices
// from the mouth corner to the lip midline, on the skin and fascia, mirrored left and right.
TEST(Rig, OrbicularisFibresRunAlongTheLips) {
  const Tissue& t = *face_tissue(1);
  const Rig& rig = default_rig_at(1);
  const std::vector<int> oo = rig.resolve("orbicularis_oris");
  ASSERT_EQ(oo.size(), 4u);
  for (int k : oo) {
    const Muscle& m = rig.muscles[k];
    ASSERT_EQ(m.contours.size(), 3u) << m.name;
    const bool upper = m.base == "orbicularis_oris.upper";
    const int corner = m.side == Side::Right ? 61 : 291;
    EXPECT_EQ(m.contours[0].front(), corner) << m.name;
    EXPECT_EQ(m.contours[0].back(), upper ? 0 : 17) << m.name << ": the vermilion midpoint";
    for (const std::vector<int>& path : m.contours) {
      double length = 0;
      for (std::size_t q = 1; q < path.size(); ++q) {
        const auto& nb = t.topology.neighbours[path[q - 1]];
        EXPECT_TRUE(std::binary_search(nb.begin(), nb.end(), path[q])) << m.name;
        length += (t.rest[path[q]] - t.rest[path[q - 1]]).norm();
      }
      const double chord = (t.rest[path.back()] - t.rest[path.front()]).norm();
      EXPECT_GT(length, chord);
      EXPECT_LT(length, 1.5 * chord) << m.name << ": the path wanders off the lip";
      EXPECT_NEAR(t.rest[path.back()].x(), 0, 1e-6) << m.name << " ends on the midline";
    }
    // 2 surfaces x 3 contours, each a chain of segments.
    std::size_t segments = 0;
    for (const auto& path : m.contours) segments += path.size() - 1;
    EXPECT_EQ(m.load.segments.size(), 2 * segments) << m.name;
    for (const auto& [i, j] : m.load.segments) EXPECT_EQ(i / t.n, j / t.n) << "same surface";
    if (m.side == Side::Left) {
      const Muscle& r = rig.muscles[rig.find(m.base + ".R")];
      ASSERT_EQ(r.contours.size(), m.contours.size());
      for (std::size_t c = 0; c < m.contours.size(); ++c) {
        ASSERT_EQ(r.contours[c].size(), m.contours[c].size()) << m.name;
        for (std::size_t q = 0; q < m.contours[c].size(); ++q) {
          const Vec3 a = t.rest[m.contours[c][q]], b = t.rest[r.contours[c][q]];
          EXPECT_LT((a - Vec3(-b.x(), b.y(), b.z())).norm(), 1e-6) << m.name << " mirrored";
        }
      }
    }
  }
}

// Weights follow the nodal mass: a thin-tissue node (tiny mass) gets a tiny share.
TEST(Rig, WeightsProportionalToMass) {
  const Tissue& t = *face_tissue(1);
  const Rig& rig = default_rig_at(1);
  for (const Muscle& m : rig.muscles) {
    double mass = 0;
    for (int i : m.load.nodes) mass += t.mass[i];
    for (std::size_t q = 0; q < m.load.nodes.size(); ++q) {
      // w = m f / sum(m f) with f <= 1, hence w / m <= 1 / sum(m f); and sum(m f) >= ... the
      // bound used: no node gets more than its mass share divided by the mean fall-off.
      const double share = m.load.weights[q] / (t.mass[m.load.nodes[q]] / mass);
      EXPECT_LT(share, 50.0) << m.name << " node " << m.load.nodes[q];
    }
  }
  // The mouth corner's skin node (about 0.2 mg) gets almost nothing of zygomaticus major.
  const Muscle& zm = rig.muscles[rig.find("zygomaticus_major.R")];
  for (std::size_t q = 0; q < zm.load.nodes.size(); ++q)
    if (zm.load.nodes[q] == 61) {
      EXPECT_LT(zm.load.weights[q], 0.01);
    }
}

// The force is spread so that its distribution hardly depends on the mesh resolution: the
// weighted centre of each muscle's load at levels 1 and 2 agrees within a few millimetres.
TEST(Rig, LoadCentreIndependentOfResolution) {
  if (test::sanitizer_build()) GTEST_SKIP() << "level 2 skipped under the sanitizer";
  const Tissue& t1 = *face_tissue(1);
  const Tissue& t2 = *face_tissue(2);
  const Rig& r1 = default_rig_at(1);
  const Rig& r2 = default_rig_at(2);
  ASSERT_EQ(r1.muscles.size(), r2.muscles.size());
  for (std::size_t k = 0; k < r1.muscles.size(); ++k) {
    auto centre = [](const Tissue& t, const MuscleLoad& l) {
      Vec3 c = Vec3::Zero();
      for (std::size_t q = 0; q < l.nodes.size(); ++q) c += l.weights[q] * t.rest[l.nodes[q]];
      return c;
    };
    const double d = (centre(t1, r1.muscles[k].load) - centre(t2, r2.muscles[k].load)).norm();
    EXPECT_LT(d, 4e-3) << r1.muscles[k].name;
    EXPECT_EQ(r1.muscles[k].f_max_n, r2.muscles[k].f_max_n);
  }
}

TEST(Rig, ResolveNamesAndGroups) {
  const Rig& rig = default_rig_at(0);
  EXPECT_EQ(rig.resolve("risorius.L"), std::vector<int>{rig.find("risorius.L")});
  const auto both = rig.resolve("risorius");
  ASSERT_EQ(both.size(), 2u);
  expect_error([&] { (void)rig.resolve("zygomaticus_maximus"); },
               {"unknown muscle 'zygomaticus_maximus'", "zygomaticus_major"});
  expect_error([&] { (void)rig.resolve("risorius.X", "--activate"); },
               {"--activate", "risorius.X"});
}

TEST(Rig, ParalysisAndWeakness) {
  const Rig& rig = default_rig_at(0);
  Impairment imp;
  imp.paralysed_sides = {Side::Left};
  imp.scale["depressor_anguli_oris.R"] = 0.3;
  const std::vector<double> s = muscle_scales(rig, imp);
  for (std::size_t k = 0; k < rig.muscles.size(); ++k) {
    const Muscle& m = rig.muscles[k];
    if (m.side == Side::Left) {
      EXPECT_EQ(s[k], 0.0) << m.name;
    } else if (m.name == "depressor_anguli_oris.R") {
      EXPECT_DOUBLE_EQ(s[k], 0.3);
    } else {
      EXPECT_EQ(s[k], 1.0) << m.name;
    }
  }
  std::vector<double> act(rig.muscles.size(), 0.5);
  const Controls c = make_controls(rig, act, s);
  const int dao = rig.find("depressor_anguli_oris.R");
  EXPECT_DOUBLE_EQ(c.input_n[dao], 0.5 * rig.muscles[dao].f_max_n * 0.3);
  EXPECT_EQ(c.input_n[rig.find("depressor_anguli_oris.L")], 0.0);

  Impairment bad;
  bad.scale["depressor_anguli_oris.R"] = 1.5;
  expect_error([&] { (void)muscle_scales(rig, bad); }, {"depressor_anguli_oris.R", "[0, 1]"});
  Impairment unknown;
  unknown.scale["nosuch"] = 0.5;
  expect_error([&] { (void)muscle_scales(rig, unknown); }, {"unknown muscle 'nosuch'"});
  EXPECT_EQ(parse_side("L"), Side::Left);
  EXPECT_EQ(parse_side("right"), Side::Right);
  expect_error([] { (void)parse_side("up"); }, {"unknown side 'up'"});
}

TEST(Rig, ActivationOutsideRangeIsAnError) {
  const Rig& rig = default_rig_at(0);
  std::vector<double> act(rig.muscles.size(), 0.0);
  act[3] = 1.2;
  expect_error([&] { (void)make_controls(rig, act); },
               {rig.muscles[3].name, "activation 1.2 outside [0, 1]"});
  act[3] = -0.1;
  expect_error([&] { (void)make_controls(rig, act); }, {"outside [0, 1]"});
  act.pop_back();
  expect_error([&] { (void)make_controls(rig, act); }, {"activations"});
}

// --- validation ----------------------------------------------------------------------------

TEST(RigFile, ValidMinimalRig) {
  const RigSpec spec = parse_rig_spec(one_muscle_rig(kLinear), "mini.json");
  ASSERT_EQ(spec.muscles.size(), 1u);
  const Rig rig = build_rig(*face_tissue(0), spec);
  ASSERT_EQ(rig.muscles.size(), 2u);
  EXPECT_EQ(rig.muscles[0].name, "test_muscle.R");
  EXPECT_EQ(rig.muscles[1].name, "test_muscle.L");
}

TEST(RigFile, UnknownLandmark) {
  const RigSpec spec = parse_rig_spec(
      one_muscle_rig(R"("kind": "linear", "side": "R", "origin": 999, "insertion": 61,
                        "width_mm": 5, "thickness_mm": 2)"),
      "bad_landmark.json");
  expect_error([&] { (void)build_rig(*face_tissue(0), spec); },
               {"bad_landmark.json", "test_muscle.R", "origin", "unknown landmark 999"});
  const RigSpec named =
      parse_rig_spec(one_muscle_rig(R"("kind": "linear", "side": "R", "origin": "cheekbone_right",
                        "insertion": "no_such_point", "width_mm": 5, "thickness_mm": 2)"),
                     "named.json");
  expect_error([&] { (void)build_rig(*face_tissue(0), named); },
               {"named.json", "test_muscle.R", "insertion", "unknown landmark 'no_such_point'"});
}

TEST(RigFile, NegativeWidth) {
  expect_error(
      [] {
        (void)parse_rig_spec(
            one_muscle_rig(R"("kind": "linear", "side": "R", "origin": 123, "insertion": 61,
                              "width_mm": -8.5, "thickness_mm": 3)"),
            "neg.json");
      },
      {"neg.json", "muscle 'test_muscle'", "field 'width_mm'", "must be > 0", "-8.5"});
}

TEST(RigFile, MissingField) {
  expect_error(
      [] {
        (void)parse_rig_spec(one_muscle_rig(R"("kind": "linear", "side": "R", "origin": 123,
                                              "width_mm": 8.5, "thickness_mm": 3)"),
                             "missing.json");
      },
      {"missing.json", "muscle 'test_muscle'", "missing field 'insertion'"});
  expect_error([] { (void)parse_rig_spec(R"({"muscles": [{"kind": "linear"}]})", "noname.json"); },
               {"noname.json", "muscle 0", "missing field 'name'"});
  expect_error([] { (void)parse_rig_spec(R"({"notes": "x"})", "nomuscles.json"); },
               {"nomuscles.json", "missing field 'muscles'"});
}

TEST(RigFile, BadKindSideAndFields) {
  expect_error(
      [] {
        (void)parse_rig_spec(
            one_muscle_rig(R"("kind": "spiral", "side": "R", "origin": 123, "insertion": 61,
                              "width_mm": 8.5, "thickness_mm": 3)"),
            "kind.json");
      },
      {"kind.json", "muscle 'test_muscle'", "field 'kind'", "unknown kind 'spiral'"});
  expect_error(
      [] {
        (void)parse_rig_spec(
            one_muscle_rig(R"("kind": "linear", "side": "up", "origin": 123, "insertion": 61,
                              "width_mm": 8.5, "thickness_mm": 3)"),
            "side.json");
      },
      {"side.json", "field 'side'", "unknown side 'up'"});
  expect_error(
      [] {
        (void)parse_rig_spec(one_muscle_rig(std::string(kLinear) + R"(, "widht_mm": 3)"),
                             "typo.json");
      },
      {"typo.json", "unknown field 'widht_mm'"});
  expect_error(
      [] {
        (void)parse_rig_spec(one_muscle_rig(R"("kind": "sphincter", "side": "none",
                                              "axis": [61, 291], "width_mm": 8, "thickness_mm": 3)"),
                             "centre.json");
      },
      {"centre.json", "missing field 'centre'"});
  expect_error(
      [] {
        (void)parse_rig_spec(one_muscle_rig(std::string(kLinear) + R"(, "surfaces": ["bone"])"),
                             "bone.json");
      },
      {"bone.json", "field 'surfaces'", "skin and fascia"});
  expect_error(
      [] {
        (void)parse_rig_spec(one_muscle_rig(std::string(kLinear) + R"(, "width_mm": "wide")"),
                             "type.json");
      },
      {"type.json", "field 'width_mm'", "expected a number"});
}

TEST(RigFile, SphincterAlongContoursAndTowardAnAxis) {
  const char* kRing = R"("kind": "sphincter", "side": "R", "width_mm": 8, "thickness_mm": 3,
                          "contours": [[61, 185, 40, 39, 37, 0]])";
  const RigSpec spec = parse_rig_spec(
      one_muscle_rig(std::string(kRing) + R"(, "ring_axis": [0, 0, 2], "protrusion": 0.25)"),
      "ring.json");
  ASSERT_EQ(spec.muscles.size(), 1u);
  ASSERT_EQ(spec.muscles[0].contours.size(), 1u);
  EXPECT_EQ(spec.muscles[0].contours[0].size(), 6u);
  EXPECT_NEAR((spec.muscles[0].ring_axis - Vec3::UnitZ()).norm(), 0, 1e-12) << "normalised";
  const Rig rig = build_rig(*face_tissue(0), spec);
  const Muscle& m = rig.muscles.at(0);
  EXPECT_EQ(m.contours.at(0).front(), 61);
  EXPECT_EQ(m.contours.at(0).back(), 0);
  EXPECT_FALSE(m.load.toward_point);
  for (const Vec3& d : m.load.directions) EXPECT_NEAR((d - Vec3::UnitZ()).norm(), 0, 1e-12);
  // A cylinder sphincter pulled toward an axis through its centre.
  const RigSpec axis = parse_rig_spec(
      one_muscle_rig(R"("kind": "sphincter", "side": "R", "width_mm": 8, "thickness_mm": 3,
                        "axis": [61, 0], "centre": {"landmarks": [13, 14]},
                        "ring_axis": [0, 0, 1], "protrusion": 0.3)"),
      "axis.json");
  const Rig axis_rig = build_rig(*face_tissue(0), axis);
  const Muscle& a = axis_rig.muscles.at(0);
  EXPECT_TRUE(a.load.toward_point);
  EXPECT_NEAR((a.load.axis - Vec3::UnitZ()).norm(), 0, 1e-12);
  EXPECT_EQ(a.load.protrusion, 0.3);
  // Errors name the file, the muscle and the field.
  const std::vector<std::pair<std::string, std::vector<std::string>>> bad = {
      {std::string(kRing) + R"(, "axis": [61, 0])", {"field 'axis'", "no axis or centre"}},
      {std::string(kLinear) + R"(, "contours": [[61, 0]])", {"field 'contours'", "sphincter"}},
      {R"("kind": "sphincter", "side": "R", "width_mm": 8, "thickness_mm": 3,
          "contours": [[61]])",
       {"field 'contours'", "at least two landmarks"}},
      {std::string(kRing) + R"(, "protrusion": 0.5)", {"field 'protrusion'", "ring_axis"}},
      {std::string(kRing) + R"(, "ring_axis": [0, 0, 1], "protrusion": 1)",
       {"field 'protrusion'", "[0, 1)"}},
      {std::string(kRing) + R"(, "ring_axis": [0, 0])", {"field 'ring_axis'", "[x, y, z]"}},
      {std::string(kRing) + R"(, "ring_axis": [0, 0, 1], "normal_fraction": 0.5)",
       {"field 'ring_axis'", "normal_fraction 1"}},
  };
  for (const auto& [fields, words] : bad) {
    const std::string msg =
        test::error_of([&f = fields] { (void)parse_rig_spec(one_muscle_rig(f), "bad.json"); });
    std::vector<std::string> expect = {"bad.json", "muscle 'test_muscle'"};
    expect.insert(expect.end(), words.begin(), words.end());
    for (const std::string& w : expect)
      EXPECT_NE(msg.find(w), std::string::npos) << "message lacks \"" << w << "\": " << msg;
  }
  // A landmark unknown to the face: named when the rig is built.
  const RigSpec far = parse_rig_spec(
      one_muscle_rig(R"("kind": "sphincter", "side": "R", "width_mm": 8, "thickness_mm": 3,
                        "contours": [[61, 4000]])"),
      "far.json");
  expect_error([&] { (void)build_rig(*face_tissue(0), far); },
               {"far.json", "contour 1", "unknown landmark 4000"});
}

TEST(RigFile, DuplicateAndMalformed) {
  expect_error(
      [] {
        (void)parse_rig_spec(std::string(R"({"muscles": [{"name": "a", )") + kLinear +
                                 R"(}, {"name": "a", )" + kLinear + "}]}",
                             "dup.json");
      },
      {"dup.json", "'a.R' is defined twice"});
  expect_error([] { (void)parse_rig_spec("{\"muscles\": [", "broken.json"); },
               {"broken.json", "not valid JSON"});
  expect_error([] { (void)load_rig_spec("/no/such/rig.json"); },
               {"/no/such/rig.json", "cannot open"});
}

TEST(RigFile, EmptySelectionIsAnError) {
  const RigSpec spec = parse_rig_spec(one_muscle_rig(R"("kind": "linear", "side": "R",
                        "origin": {"landmark": 123, "offset_mm": [0, 0, 80]},
                        "insertion": {"landmark": 61, "offset_mm": [0, 0, 80]},
                        "width_mm": 4, "thickness_mm": 3)"),
                                      "thin.json");
  expect_error([&] { (void)build_rig(*face_tissue(0), spec); },
               {"thin.json", "test_muscle.R", "selects no free node"});
}

}  // namespace
}  // namespace sabiom
