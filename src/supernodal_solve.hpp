// Internal: triangular solves with a copy of a CHOLMOD supernodal LL^T factor, in single or
// double precision, without BLAS and without allocation per solve.
//
// Backward Euler's constant system matrix is factorised once and then solved with hundreds of
// times (one back-substitution per Newton iteration, and one per new contact of the Woodbury
// updates). Such a solve is bound by memory traffic: it reads the whole factor twice (forward and
// backward), 1.5 M entries at level 1 and 7.9 M at level 2. In single precision it reads half
// the bytes. The loss of accuracy does not reach the result: the direction is only a
// preconditioned step of a Newton (chord) iteration whose residual is evaluated in double
// precision, and whose matrix already differs from the tangent by far more than float rounding
// (relative ~1e-7 times the matrix's condition number, ~1e4-1e5 here).
#pragma once

#include <Eigen/Core>
#include <vector>

struct cholmod_factor_struct;

namespace sabiom {

template <typename Scalar>
class SupernodalSolve {
 public:
  // Copies the factor `L` (supernodal, LL^T, int indices, real double values) of P A P^T.
  void assign(const cholmod_factor_struct& L);
  [[nodiscard]] bool empty() const { return n_ == 0; }
  [[nodiscard]] int size() const { return n_; }
  // Entries of the factor held [-].
  [[nodiscard]] std::size_t entries() const { return x_.size(); }
  // x = A^-1 b. Not safe to call on one object from several threads at once (scratch buffer).
  void solve(const Eigen::VectorXd& b, Eigen::VectorXd& x) const;
  // X = A^-1 B, column by column within each supernode, so that the factor is read from memory
  // once for all columns (then from cache); each column gets the same bits as solve() gives it.
  void solve(const Eigen::MatrixXd& B, Eigen::MatrixXd& X) const;

 private:
  void sweep(int m) const;
  // Columns of the scratch start 64-byte aligned, like the first: the vectorised loops then
  // split every column alike.
  [[nodiscard]] std::size_t column_stride() const {
    return (static_cast<std::size_t>(n_) + 15) / 16 * 16;
  }
  int n_ = 0;
  std::vector<int> super_, pi_, px_, rows_, perm_;
  // Aligned, so that the vectorised loops sum in the same order in every run (determinism).
  using Buffer = std::vector<Scalar, Eigen::aligned_allocator<Scalar>>;
  Buffer x_;
  mutable Buffer work_, tmp_;
};

extern template class SupernodalSolve<float>;
extern template class SupernodalSolve<double>;

}  // namespace sabiom
