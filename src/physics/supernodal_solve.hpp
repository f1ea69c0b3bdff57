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
  // Share of the factor's entries in the two independent parts [-] (the rest: their ancestors).
  [[nodiscard]] double parallel_share() const;
  // x = A^-1 b, on up to `threads` threads (the two independent subtrees of the elimination tree
  // in parallel). The same bits for any thread count: each part accumulates its updates of the
  // shared ancestors in its own buffer, added in a fixed order. Not safe to call on one object
  // from several threads at once (scratch buffers).
  void solve(const Eigen::VectorXd& b, Eigen::VectorXd& x, int threads = 1) const;
  // X = A^-1 B, column by column within each supernode, so that the factor is read from memory
  // once for all columns (then from cache); each column gets the same bits as solve() gives it.
  void solve(const Eigen::MatrixXd& B, Eigen::MatrixXd& X, int threads = 1) const;

 private:
  // Supernode s: its first column, columns, rows (the diagonal block's included), rows below
  // the diagonal block, row indices and entries (column-major, leading dimension nr).
  struct Extent {
    int k1, nc, nr, nb;
    const int* rows;
    const Scalar* x;
  };
  [[nodiscard]] Extent extent(int s) const;
  void sweep(int m, int threads) const;
  void forward(const std::vector<int>& supernodes, int m, Scalar* acc, Scalar* t) const;
  void backward(const std::vector<int>& supernodes, int m, Scalar* t) const;
  // Columns of the scratch start 64-byte aligned, like the first: the vectorised loops then
  // split every column alike.
  [[nodiscard]] std::size_t column_stride() const {
    return (static_cast<std::size_t>(n_) + 15) / 16 * 16;
  }
  int n_ = 0;
  std::vector<int> super_, pi_, px_, rows_, perm_;
  // Supernodes of the two independent parts (subtrees of the elimination tree) and of their
  // ancestors (`top_`), each in ascending (topological) order; owner_[column]: 0, 1 or 2 (top).
  std::vector<int> part_[2], top_, top_columns_;
  std::vector<unsigned char> owner_;
  // Aligned, so that the vectorised loops sum in the same order in every run (determinism).
  using Buffer = std::vector<Scalar, Eigen::aligned_allocator<Scalar>>;
  Buffer x_;
  mutable Buffer work_, tmp_[2], acc_[2];
};

extern template class SupernodalSolve<float>;
extern template class SupernodalSolve<double>;

}  // namespace sabiom
