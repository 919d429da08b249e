#include "cas/sensing_gain.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace cas {

SensingGain::SensingGain(const SensingModel& model, const Grid& grid, std::shared_ptr<const InformationTable> info)
    : grid_(grid), info_(std::move(info)) {
  if (!info_) throw std::invalid_argument("SensingGain: no information table");
  for (const auto& d : model.disk()) {
    dx_.push_back(d.dx);
    dy_.push_back(d.dy);
    linear_.push_back(static_cast<std::ptrdiff_t>(d.dy) * grid_.nx() + d.dx);
    weight_.push_back(d.weight);
    weight_sum_ += d.weight;
    radius_cells_ = std::max({radius_cells_, std::abs(d.dx), std::abs(d.dy)});
    // Distinct weights by exact equality: a term is shared only by disk cells
    // whose weight is the same double.
    const auto it = std::find(weights_.begin(), weights_.end(), d.weight);
    weight_id_.push_back(static_cast<std::uint32_t>(it - weights_.begin()));
    if (it == weights_.end()) weights_.push_back(d.weight);
  }
  const std::size_t n = weights_.size();
  if (n > 0 && n <= 64 && grid_.size() <= kMaxKeptTerms / n) {
    key_.assign(grid_.size(), Key{std::numeric_limits<double>::quiet_NaN(), 0});
    terms_.assign(grid_.size() * n, 0.0);
    for (std::size_t k = 0; k < linear_.size(); ++k)
      term_offset_.push_back(linear_[k] * static_cast<std::ptrdiff_t>(n) + weight_id_[k]);
  }
}

double SensingGain::direct(Cell c0, const std::vector<double>& S, const std::vector<double>& I) const {
  const InformationTable& info = *info_;
  const int r = radius_cells_;
  const int x = grid_.ix(c0), y = grid_.iy(c0);
  const std::size_t n = linear_.size();
  if (x >= r && y >= r && x + r < grid_.nx() && y + r < grid_.ny()) {
    // Interior: the whole disk is in the grid; linear offsets, no checks.
    // Four partial sums in a fixed order: the additions pipeline instead of
    // waiting on one another, and the result is still reproducible.
    const double* Sc = S.data() + c0;
    const double* Ic = I.data() + c0;
    double acc[4] = {0, 0, 0, 0};
    std::size_t k = 0;
    for (; k + 4 <= n; k += 4)
      for (std::size_t l = 0; l < 4; ++l) {
        const std::ptrdiff_t o = linear_[k + l];
        acc[l] += info(Sc[o] + weight_[k + l]) - Ic[o];
      }
    for (; k < n; ++k) acc[0] += info(Sc[linear_[k]] + weight_[k]) - Ic[linear_[k]];
    return (acc[0] + acc[1]) + (acc[2] + acc[3]);
  }
  double gain = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const int qx = x + dx_[k], qy = y + dy_[k];
    if (!grid_.contains(qx, qy)) continue;
    const Cell q = grid_.index(qx, qy);
    gain += info(S[q] + weight_[k]) - I[q];
  }
  return gain;
}

double SensingGain::cached(Cell c0, const std::vector<double>& S, const std::vector<double>& I) {
  if (!caching()) return direct(c0, S, I);
  const InformationTable& info = *info_;
  const int r = radius_cells_;
  const int x = grid_.ix(c0), y = grid_.iy(c0);
  const std::size_t n = linear_.size();
  const auto K = static_cast<std::ptrdiff_t>(weights_.size());
  // Raw pointers into the buffers: the stores below cannot alias them.
  const double* Sp = S.data();
  const double* Ip = I.data();
  Key* key = key_.data();
  double* T = terms_.data();
  const double* w = weights_.data();
  const std::uint32_t* wid = weight_id_.data();
  std::uint64_t computed = 0;
  // The kept term of disk cell k at cell q (the term index t = q * K + id).
  auto term = [&](Cell q, std::uint32_t j, std::ptrdiff_t t) {
    Key& kq = key[q];
    const double s = Sp[q];
    if (kq.S != s) kq.S = s, kq.have = 0;  // NaN at first: never equal
    if (!(kq.have >> j & 1u)) {
      T[t] = info(s + w[j]) - Ip[q];
      kq.have |= std::uint64_t{1} << j;
      ++computed;
    }
    return T[t];
  };
  double gain;
  if (x >= r && y >= r && x + r < grid_.nx() && y + r < grid_.ny()) {
    // The interior sum of direct(), term by term.
    const std::ptrdiff_t* lin = linear_.data();
    const std::ptrdiff_t* off = term_offset_.data();
    const std::ptrdiff_t t0 = static_cast<std::ptrdiff_t>(c0) * K;
    double acc[4] = {0, 0, 0, 0};
    std::size_t k = 0;
    for (; k + 4 <= n; k += 4)
      for (std::size_t l = 0; l < 4; ++l)
        acc[l] += term(static_cast<Cell>(c0 + lin[k + l]), wid[k + l], t0 + off[k + l]);
    for (; k < n; ++k) acc[0] += term(static_cast<Cell>(c0 + lin[k]), wid[k], t0 + off[k]);
    gain = (acc[0] + acc[1]) + (acc[2] + acc[3]);
  } else {
    gain = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      const int qx = x + dx_[k], qy = y + dy_[k];
      if (!grid_.contains(qx, qy)) continue;
      const Cell q = grid_.index(qx, qy);
      gain += term(q, wid[k], static_cast<std::ptrdiff_t>(q) * K + wid[k]);
    }
  }
  terms_computed_ += computed;
  return gain;
}

void SensingGain::prepare(Cell centre, const std::vector<Offset>& moves, const std::vector<double>& S,
                          const std::vector<double>& I) {
  prepared_ = false;
  if (!caching()) return;
  bool same = moves.size() == pattern_moves_.size();
  for (std::size_t i = 0; same && i < moves.size(); ++i)
    same = moves[i].dx == pattern_moves_[i].first && moves[i].dy == pattern_moves_[i].second;
  if (!same) {
    std::vector<std::pair<int, int>> m;
    for (const auto& o : moves) m.emplace_back(o.dx, o.dy);
    // The union of the moves' disks, with the weights each window cell is
    // needed at (a window of side 2 (reach + radius) + 1).
    int reach = 0;
    for (const auto& [dx, dy] : m) reach = std::max({reach, std::abs(dx), std::abs(dy)});
    const int R = reach + radius_cells_, side = 2 * R + 1;
    std::vector<std::uint64_t> need(static_cast<std::size_t>(side) * side, 0);
    for (const auto& [mx, my] : m)
      for (std::size_t k = 0; k < linear_.size(); ++k)
        need[static_cast<std::size_t>(my + dy_[k] + R) * side + (mx + dx_[k] + R)] |= std::uint64_t{1} << weight_id_[k];
    pattern_.clear();
    for (int wy = 0; wy < side; ++wy)
      for (int wx = 0; wx < side; ++wx)
        if (const auto b = need[static_cast<std::size_t>(wy) * side + wx]) pattern_.push_back({wx - R, wy - R, b});
    pattern_moves_ = std::move(m);
  }
  const InformationTable& info = *info_;
  const auto K = weights_.size();
  const int x = grid_.ix(centre), y = grid_.iy(centre);
  std::uint64_t computed = 0;
  const std::uint64_t all = K == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << K) - 1;
  for (const WindowCell& wc : pattern_) {
    const int qx = x + wc.dx, qy = y + wc.dy;
    if (!grid_.contains(qx, qy)) continue;
    const Cell q = grid_.index(qx, qy);
    Key& kq = key_[q];
    const double s = S[q];
    if (kq.S != s) kq.S = s, kq.have = 0;  // NaN at first: never equal
    std::uint64_t missing = wc.need & ~kq.have;
    if (!missing) continue;
    // A cell that lacks a term gets all of its terms, in one batch: the
    // others are the same doubles, needed by the next plans' windows.
    kq.have = all;
    info.increments(s, weights_.data(), K, I[q], terms_.data() + q * K);
    computed += K;
  }
  terms_computed_ += computed;
  prepared_ = true;
}

double SensingGain::prepared(Cell c0, const std::vector<double>& S, const std::vector<double>& I) {
  if (!prepared_) return cached(c0, S, I);
  const int r = radius_cells_;
  const int x = grid_.ix(c0), y = grid_.iy(c0);
  const std::size_t n = linear_.size();
  const auto K = static_cast<std::ptrdiff_t>(weights_.size());
  const double* T = terms_.data();
  if (x >= r && y >= r && x + r < grid_.nx() && y + r < grid_.ny()) {
    // The interior sum of direct(), each term read instead of computed.
    const double* Tc = T + static_cast<std::ptrdiff_t>(c0) * K;
    const std::ptrdiff_t* off = term_offset_.data();
    double acc[4] = {0, 0, 0, 0};
    std::size_t k = 0;
    for (; k + 4 <= n; k += 4) {
      acc[0] += Tc[off[k]];
      acc[1] += Tc[off[k + 1]];
      acc[2] += Tc[off[k + 2]];
      acc[3] += Tc[off[k + 3]];
    }
    for (; k < n; ++k) acc[0] += Tc[off[k]];
    return (acc[0] + acc[1]) + (acc[2] + acc[3]);
  }
  double gain = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const int qx = x + dx_[k], qy = y + dy_[k];
    if (!grid_.contains(qx, qy)) continue;
    gain += T[static_cast<std::ptrdiff_t>(grid_.index(qx, qy)) * K + weight_id_[k]];
  }
  return gain;
}

}  // namespace cas
