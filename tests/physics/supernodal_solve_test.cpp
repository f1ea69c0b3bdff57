// The triangular solves with a copy of CHOLMOD's supernodal factor (src/supernodal_solve.hpp):
// in double precision they agree with CHOLMOD's own solve to rounding; in single precision the
// solution keeps the accuracy that float rounding and the matrix's condition number allow.
#include "physics/supernodal_solve.hpp"

#include <gtest/gtest.h>

#include <Eigen/CholmodSupport>
#include <Eigen/Sparse>
#include <random>
#include <vector>

namespace sabiom {
namespace {

struct Llt : Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>, Eigen::Lower> {
  [[nodiscard]] const cholmod_factor& factor() const { return *this->m_cholmodFactor; }
};

// A 3x3-block stiffness-like matrix on an n x n grid with diagonal neighbours (an elastic sheet
// of the face's kind: anisotropic blocks, stiff and soft directions), plus a small mass term.
Eigen::SparseMatrix<double> sheet_matrix(int n, double mass) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Triplet<double>> t;
  auto id = [n](int i, int j) { return i * n + j; };
  auto spring = [&](int a, int b) {
    Eigen::Vector3d d(u(rng), u(rng), 0.3 * u(rng));
    d.normalize();
    const Eigen::Matrix3d k = 50.0 * d * d.transpose() + 2.0 * Eigen::Matrix3d::Identity();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        t.emplace_back(3 * a + r, 3 * a + c, k(r, c));
        t.emplace_back(3 * b + r, 3 * b + c, k(r, c));
        t.emplace_back(3 * a + r, 3 * b + c, -k(r, c));
        t.emplace_back(3 * b + r, 3 * a + c, -k(r, c));
      }
  };
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      if (i + 1 < n) spring(id(i, j), id(i + 1, j));
      if (j + 1 < n) spring(id(i, j), id(i, j + 1));
      if (i + 1 < n && j + 1 < n) spring(id(i, j), id(i + 1, j + 1));
    }
  for (int q = 0; q < 3 * n * n; ++q) t.emplace_back(q, q, mass);
  Eigen::SparseMatrix<double> A(3 * n * n, 3 * n * n);
  A.setFromTriplets(t.begin(), t.end());
  return A;
}

double relative_error(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return (a - b).norm() / b.norm();
}

TEST(SupernodalSolve, AgreesWithCholmodInDoubleAndSolvesInSingleToTheConditionAllowed) {
  const Eigen::SparseMatrix<double> A = sheet_matrix(40, 0.05);
  Llt llt;
  llt.compute(A);
  ASSERT_EQ(llt.info(), Eigen::Success);
  ASSERT_TRUE(llt.factor().is_super);
  SupernodalSolve<double> d;
  SupernodalSolve<float> f;
  EXPECT_TRUE(d.empty());
  d.assign(llt.factor());
  f.assign(llt.factor());
  EXPECT_EQ(d.size(), A.rows());
  EXPECT_GT(d.entries(), static_cast<std::size_t>(A.nonZeros() / 2));
  std::mt19937 rng(3);
  std::normal_distribution<double> g;
  Eigen::VectorXd b(A.rows());
  for (int k = 0; k < b.size(); ++k) b[k] = g(rng);
  const Eigen::VectorXd ref = llt.solve(b);
  Eigen::VectorXd xd, xf;
  d.solve(b, xd);
  f.solve(b, xf);
  EXPECT_LT(relative_error(xd, ref), 1e-12);
  EXPECT_LT((A * xd - b).norm() / b.norm(), 1e-12);
  // Single precision: relative error ~ condition number x 6e-8 (here the soft modes of the
  // sheet against its stiff springs, a condition number of ~1e4-1e5).
  const double err = relative_error(xf, ref);
  EXPECT_LT(err, 1e-2);
  EXPECT_GT(err, 1e-9);  // it is the float copy that solved
  // The two independent subtrees hold most of the factor; two threads give the same bits.
  EXPECT_GT(f.parallel_share(), 0.5);
  EXPECT_LE(f.parallel_share(), 1.0);
  Eigen::VectorXd two;
  f.solve(b, two, 2);
  EXPECT_EQ(two, xf);
  // Solving again (scratch reused) gives the same bits.
  Eigen::VectorXd again;
  f.solve(b, again);
  EXPECT_EQ(again, xf);
  // Several right-hand sides at once: each column as solve() gives it alone, to the bit.
  Eigen::MatrixXd R(A.rows(), 3), X;
  R.col(0) = b;
  R.col(1) = Eigen::VectorXd::Ones(A.rows());
  R.col(2) = -2 * b;
  f.solve(R, X);
  ASSERT_EQ(X.rows(), A.rows());
  ASSERT_EQ(X.cols(), 3);
  for (int c = 0; c < 3; ++c) {
    Eigen::VectorXd one;
    f.solve(Eigen::VectorXd(R.col(c)), one);
    EXPECT_EQ(Eigen::VectorXd(X.col(c)), one) << "column " << c;
  }
  Eigen::MatrixXd X2;
  f.solve(R, X2, 2);
  EXPECT_EQ(X2, X);
  d.solve(R, X);
  EXPECT_LT((A * X - R).norm() / R.norm(), 1e-12);
  // A second factor assigned over the first replaces it.
  const Eigen::SparseMatrix<double> B = sheet_matrix(12, 1.0);
  Llt llt_b;
  llt_b.compute(B);
  ASSERT_EQ(llt_b.info(), Eigen::Success);
  d.assign(llt_b.factor());
  const Eigen::VectorXd bb = Eigen::VectorXd::Ones(B.rows());
  d.solve(bb, xd);
  EXPECT_LT((B * xd - bb).norm() / bb.norm(), 1e-12);
}

}  // namespace
}  // namespace sabiom
