#include "supernodal_solve.hpp"

#include <cholmod.h>

#include <algorithm>
#include <cassert>

namespace sabiom {

template <typename Scalar>
void SupernodalSolve<Scalar>::assign(const cholmod_factor& L) {
  assert(L.is_super && L.is_ll && L.itype == CHOLMOD_INT && L.xtype == CHOLMOD_REAL &&
         L.dtype == CHOLMOD_DOUBLE);
  n_ = static_cast<int>(L.n);
  const int ns = static_cast<int>(L.nsuper);
  const int* super = static_cast<const int*>(L.super);
  const int* pi = static_cast<const int*>(L.pi);
  const int* px = static_cast<const int*>(L.px);
  super_.assign(super, super + ns + 1);
  pi_.assign(pi, pi + ns + 1);
  px_.assign(px, px + ns + 1);
  rows_.assign(static_cast<const int*>(L.s), static_cast<const int*>(L.s) + pi[ns]);
  perm_.assign(static_cast<const int*>(L.Perm), static_cast<const int*>(L.Perm) + n_);
  const double* v = static_cast<const double*>(L.x);
  x_.resize(static_cast<std::size_t>(px[ns]));
  for (std::size_t k = 0; k < x_.size(); ++k) x_[k] = static_cast<Scalar>(v[k]);
  int widest = 0;
  for (int s = 0; s < ns; ++s) widest = std::max(widest, pi[s + 1] - pi[s]);
  tmp_.resize(static_cast<std::size_t>(widest));
}

template <typename Scalar>
void SupernodalSolve<Scalar>::solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const {
  assert(b.size() == n_);
  if (work_.size() < static_cast<std::size_t>(n_)) work_.resize(static_cast<std::size_t>(n_));
  for (int k = 0; k < n_; ++k) work_[k] = static_cast<Scalar>(b[perm_[k]]);
  sweep(1);
  x.resize(n_);
  for (int k = 0; k < n_; ++k) x[perm_[k]] = static_cast<double>(work_[k]);
}

template <typename Scalar>
void SupernodalSolve<Scalar>::solve(const Eigen::MatrixXd& B, Eigen::MatrixXd& X) const {
  assert(B.rows() == n_);
  const int m = static_cast<int>(B.cols());
  const std::size_t need = column_stride() * static_cast<std::size_t>(m);
  if (work_.size() < need) work_.resize(need);
  for (int c = 0; c < m; ++c)
    for (int k = 0; k < n_; ++k)
      work_[static_cast<std::size_t>(c) * column_stride() + k] =
          static_cast<Scalar>(B(perm_[k], c));
  sweep(m);
  X.resize(n_, m);
  for (int c = 0; c < m; ++c)
    for (int k = 0; k < n_; ++k)
      X(perm_[k], c) =
          static_cast<double>(work_[static_cast<std::size_t>(c) * column_stride() + k]);
}

// Forward (L y = P b) and backward (L^T z = y) substitution of the `m` columns in work_
// (column-major, n_ rows), supernode by supernode: its diagonal block, then the rows below it.
template <typename Scalar>
void SupernodalSolve<Scalar>::sweep(int m) const {
  using Mat = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using Vec = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Block = Eigen::Map<const Mat, 0, Eigen::OuterStride<>>;
  Scalar* t = tmp_.data();
  const int ns = static_cast<int>(super_.size()) - 1;
  for (int s = 0; s < ns; ++s) {
    const int k1 = super_[s], nc = super_[s + 1] - k1;
    const int* r = rows_.data() + pi_[s];
    const int nr = pi_[s + 1] - pi_[s], nb = nr - nc;
    const Scalar* X = x_.data() + px_[s];
    for (int c = 0; c < m; ++c) {
      Scalar* w = work_.data() + static_cast<std::size_t>(c) * column_stride();
      Eigen::Map<Vec> y1(w + k1, nc);
      Block(X, nc, nc, Eigen::OuterStride<>(nr))
          .template triangularView<Eigen::Lower>()
          .solveInPlace(y1);
      if (nb == 0) continue;
      Eigen::Map<Vec> tv(t, nb);
      tv.noalias() = Block(X + nc, nb, nc, Eigen::OuterStride<>(nr)) * y1;
      for (int j = 0; j < nb; ++j) w[r[nc + j]] -= t[j];
    }
  }
  for (int s = ns - 1; s >= 0; --s) {
    const int k1 = super_[s], nc = super_[s + 1] - k1;
    const int* r = rows_.data() + pi_[s];
    const int nr = pi_[s + 1] - pi_[s], nb = nr - nc;
    const Scalar* X = x_.data() + px_[s];
    for (int c = 0; c < m; ++c) {
      Scalar* w = work_.data() + static_cast<std::size_t>(c) * column_stride();
      Eigen::Map<Vec> y1(w + k1, nc);
      if (nb > 0) {
        for (int j = 0; j < nb; ++j) t[j] = w[r[nc + j]];
        y1.noalias() -= Block(X + nc, nb, nc, Eigen::OuterStride<>(nr)).transpose() *
                        Eigen::Map<const Vec>(t, nb);
      }
      Block(X, nc, nc, Eigen::OuterStride<>(nr))
          .transpose()
          .template triangularView<Eigen::Upper>()
          .solveInPlace(y1);
    }
  }
}

template class SupernodalSolve<float>;
template class SupernodalSolve<double>;

}  // namespace sabiom
