#include "supernodal_solve.hpp"

#include <cholmod.h>

#include <algorithm>
#include <cassert>

namespace sabiom {

namespace {

// The elimination tree of the supernodes (a supernode's parent holds its first row below the
// diagonal block; children come before parents) and the work (entries) of each subtree.
struct SupernodeTree {
  std::vector<double> subtree;             // (ns) entries of the supernode and its descendants
  std::vector<std::vector<int>> children;  // (ns)
  std::vector<int> roots;
};

SupernodeTree supernode_tree(int n, int ns, const int* super, const int* pi, const int* px,
                             const std::vector<int>& rows) {
  std::vector<int> col_super(static_cast<std::size_t>(n)), parent(ns, -1);
  for (int s = 0; s < ns; ++s)
    for (int k = super[s]; k < super[s + 1]; ++k) col_super[k] = s;
  SupernodeTree tree;
  tree.subtree.assign(ns, 0.0);
  tree.children.resize(ns);
  for (int s = 0; s < ns; ++s) {
    tree.subtree[s] += px[s + 1] - px[s];
    const int nc = super[s + 1] - super[s];
    if (pi[s + 1] - pi[s] > nc) {
      parent[s] = col_super[rows[pi[s] + nc]];
      tree.subtree[parent[s]] += tree.subtree[s];
      tree.children[parent[s]].push_back(s);
    } else {
      tree.roots.push_back(s);
    }
  }
  return tree;
}

// Subtree roots and the part (0 or 1) each goes to; the supernodes above them are shared.
struct TwoWaySplit {
  std::vector<int> roots;
  std::vector<unsigned char> part;
};

// Splits off the largest subtree's root into the shared top until the remaining subtrees share
// out best between two parts (longest-processing-time first); keeps the best split by the
// two-thread cost top + larger part.
TwoWaySplit split_in_two(const SupernodeTree& tree, const int* px) {
  TwoWaySplit best;
  std::vector<int> candidates = tree.roots;  // roots of the subtrees not yet split
  double top_work = 0, best_cost = tree.subtree.empty() ? 0 : 1e300;
  auto by_work = [&](int a, int b) {
    return tree.subtree[a] != tree.subtree[b] ? tree.subtree[a] > tree.subtree[b] : a < b;
  };
  for (int expansion = 0; expansion < 256 && !candidates.empty(); ++expansion) {
    std::sort(candidates.begin(), candidates.end(), by_work);
    double load[2] = {0, 0};
    std::vector<unsigned char> bin(candidates.size());
    for (std::size_t c = 0; c < candidates.size(); ++c) {
      bin[c] = load[1] < load[0] ? 1 : 0;
      load[bin[c]] += tree.subtree[candidates[c]];
    }
    const double cost = top_work + std::max(load[0], load[1]);
    if (cost < best_cost) {
      best_cost = cost;
      best.roots = candidates;
      best.part = bin;
    }
    const int c = candidates.front();
    candidates.erase(candidates.begin());
    top_work += px[c + 1] - px[c];
    candidates.insert(candidates.end(), tree.children[c].begin(), tree.children[c].end());
  }
  return best;
}

// Per supernode, the part that owns it: that of its split root's subtree, else 2 (the shared top).
std::vector<unsigned char> supernode_owners(const SupernodeTree& tree, const TwoWaySplit& split) {
  std::vector<unsigned char> owner(tree.subtree.size(), 2);
  for (std::size_t c = 0; c < split.roots.size(); ++c) {
    std::vector<int> stack{split.roots[c]};
    while (!stack.empty()) {
      const int s = stack.back();
      stack.pop_back();
      owner[s] = split.part[c];
      stack.insert(stack.end(), tree.children[s].begin(), tree.children[s].end());
    }
  }
  return owner;
}

}  // namespace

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
  for (auto& t : tmp_) t.resize(static_cast<std::size_t>(widest));
  const SupernodeTree tree = supernode_tree(n_, ns, super, pi, px, rows_);
  const std::vector<unsigned char> sup_owner = supernode_owners(tree, split_in_two(tree, px));
  owner_.assign(static_cast<std::size_t>(n_), 2);
  for (auto& p : part_) p.clear();
  top_.clear();
  top_columns_.clear();
  for (int s = 0; s < ns; ++s) {
    if (sup_owner[s] == 2) {
      top_.push_back(s);
      for (int k = super[s]; k < super[s + 1]; ++k) top_columns_.push_back(k);
    } else {
      part_[sup_owner[s]].push_back(s);
    }
    for (int k = super[s]; k < super[s + 1]; ++k) owner_[k] = sup_owner[s];
  }
}

template <typename Scalar>
double SupernodalSolve<Scalar>::parallel_share() const {
  double in_parts = 0;
  for (const auto& p : part_)
    for (int s : p) in_parts += px_[s + 1] - px_[s];
  return x_.empty() ? 0.0 : in_parts / static_cast<double>(x_.size());
}

template <typename Scalar>
void SupernodalSolve<Scalar>::solve(const Eigen::VectorXd& b, Eigen::VectorXd& x,
                                    int threads) const {
  assert(b.size() == n_);
  if (work_.size() < static_cast<std::size_t>(n_)) work_.resize(static_cast<std::size_t>(n_));
  for (int k = 0; k < n_; ++k) work_[k] = static_cast<Scalar>(b[perm_[k]]);
  sweep(1, threads);
  x.resize(n_);
  for (int k = 0; k < n_; ++k) x[perm_[k]] = static_cast<double>(work_[k]);
}

template <typename Scalar>
void SupernodalSolve<Scalar>::solve(const Eigen::MatrixXd& B, Eigen::MatrixXd& X,
                                    int threads) const {
  assert(B.rows() == n_);
  const int m = static_cast<int>(B.cols());
  const std::size_t ld = column_stride();
  if (work_.size() < ld * static_cast<std::size_t>(m))
    work_.resize(ld * static_cast<std::size_t>(m));
  for (int c = 0; c < m; ++c)
    for (int k = 0; k < n_; ++k)
      work_[static_cast<std::size_t>(c) * ld + k] = static_cast<Scalar>(B(perm_[k], c));
  sweep(m, threads);
  X.resize(n_, m);
  for (int c = 0; c < m; ++c)
    for (int k = 0; k < n_; ++k)
      X(perm_[k], c) = static_cast<double>(work_[static_cast<std::size_t>(c) * ld + k]);
}

template <typename Scalar>
typename SupernodalSolve<Scalar>::Extent SupernodalSolve<Scalar>::extent(int s) const {
  const int k1 = super_[s], nc = super_[s + 1] - k1, nr = pi_[s + 1] - pi_[s];
  return {k1, nc, nr, nr - nc, rows_.data() + pi_[s], x_.data() + px_[s]};
}

// Forward substitution (L y = P b) over `supernodes` (ascending) for the `m` columns in work_:
// each supernode's diagonal block, then its update of the rows below it; updates of the shared
// top's rows go to `acc` when given.
template <typename Scalar>
void SupernodalSolve<Scalar>::forward(const std::vector<int>& supernodes, int m, Scalar* acc,
                                      Scalar* t) const {
  using Mat = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using Vec = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Block = Eigen::Map<const Mat, 0, Eigen::OuterStride<>>;
  const std::size_t ld = column_stride();
  for (int s : supernodes) {
    const auto [k1, nc, nr, nb, r, X] = extent(s);
    for (int c = 0; c < m; ++c) {
      Scalar* w = work_.data() + static_cast<std::size_t>(c) * ld;
      Eigen::Map<Vec> y1(w + k1, nc);
      Block(X, nc, nc, Eigen::OuterStride<>(nr))
          .template triangularView<Eigen::Lower>()
          .solveInPlace(y1);
      if (nb == 0) continue;
      Eigen::Map<Vec> tv(t, nb);
      tv.noalias() = Block(X + nc, nb, nc, Eigen::OuterStride<>(nr)) * y1;
      if (acc) {
        Scalar* a = acc + static_cast<std::size_t>(c) * ld;
        for (int j = 0; j < nb; ++j) {
          const int row = r[nc + j];
          if (owner_[row] == 2) {
            a[row] += t[j];
          } else {
            w[row] -= t[j];
          }
        }
      } else {
        for (int j = 0; j < nb; ++j) w[r[nc + j]] -= t[j];
      }
    }
  }
}

// Backward substitution (L^T z = y) over `supernodes`, in descending order.
template <typename Scalar>
void SupernodalSolve<Scalar>::backward(const std::vector<int>& supernodes, int m, Scalar* t) const {
  using Mat = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using Vec = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Block = Eigen::Map<const Mat, 0, Eigen::OuterStride<>>;
  const std::size_t ld = column_stride();
  for (auto it = supernodes.rbegin(); it != supernodes.rend(); ++it) {
    const auto [k1, nc, nr, nb, r, X] = extent(*it);
    for (int c = 0; c < m; ++c) {
      Scalar* w = work_.data() + static_cast<std::size_t>(c) * ld;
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

// Both substitutions of the `m` columns in work_: the two independent parts (in parallel with
// two threads), their updates of the top merged in a fixed order, the top; then backward the
// top, and the parts (in parallel).
template <typename Scalar>
void SupernodalSolve<Scalar>::sweep(int m, int threads) const {
  const std::size_t ld = column_stride();
  for (auto& a : acc_)
    if (a.size() < ld * static_cast<std::size_t>(m)) a.resize(ld * static_cast<std::size_t>(m));
  for (auto& a : acc_)
    for (int c = 0; c < m; ++c)
      for (int k : top_columns_) a[static_cast<std::size_t>(c) * ld + k] = 0;
  const int nt = std::clamp(threads, 1, 2);
#pragma omp parallel for schedule(static) num_threads(nt) if (nt > 1)
  for (int p = 0; p < 2; ++p) forward(part_[p], m, acc_[p].data(), tmp_[p].data());
  for (int c = 0; c < m; ++c) {
    Scalar* w = work_.data() + static_cast<std::size_t>(c) * ld;
    const Scalar* a0 = acc_[0].data() + static_cast<std::size_t>(c) * ld;
    const Scalar* a1 = acc_[1].data() + static_cast<std::size_t>(c) * ld;
    for (int k : top_columns_) w[k] = (w[k] - a0[k]) - a1[k];
  }
  forward(top_, m, nullptr, tmp_[0].data());
  backward(top_, m, tmp_[0].data());
#pragma omp parallel for schedule(static) num_threads(nt) if (nt > 1)
  for (int p = 0; p < 2; ++p) backward(part_[p], m, tmp_[p].data());
}

template class SupernodalSolve<float>;
template class SupernodalSolve<double>;

}  // namespace sabiom
