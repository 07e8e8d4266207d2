#include "shakelab/sim/simulation.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <sstream>

#include "shakelab/vision/error.hpp"

namespace shakelab::sim {
namespace {

std::string num(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

void check_law(const ContactLaw& l, const std::string& name) {
  if (!(l.e_n > 0 && l.e_n <= 1))
    throw Error(name + ".e_n = " + num(l.e_n) + ": normal restitution must be in (0, 1]");
  if (!(l.beta0 >= -1 && l.beta0 <= 1))
    throw Error(name + ".beta0 = " + num(l.beta0) + ": tangential restitution must be in [-1, 1]");
  if (!(l.mu >= 0)) throw Error(name + ".mu = " + num(l.mu) + ": friction coefficient must be >= 0");
}

// Slack on the cell size so that a particle a round-off outside its cell still
// finds every partner within one cell.
constexpr double kCellSlack = 1.0 + 1e-6;

// From this many particles on (~2.5 MB of particle data, events and cells: beyond a
// 1 MB L2 cache) process() prefetches the next event's data (measured: 7 % slower at
// N = 4 000, where everything is cached, faster at 10^5).
constexpr std::size_t kPrefetchMinParticles = 16384;

}  // namespace

void SystemConfig::validate() const {
  if (!(diameter_m > 0)) throw Error("diameter_m = " + num(diameter_m) + ": must be > 0");
  const char* names[3] = {"length_m", "depth_m", "height_m"};
  const double len[3] = {length_m, depth_m, height_m};
  for (int k = 0; k < 3; ++k) {
    if (!(len[k] >= diameter_m))
      throw Error(std::string(names[k]) + " = " + num(len[k]) + ": must be at least one diameter (" +
                  num(diameter_m) + " m)");
    if (periodic[static_cast<std::size_t>(k)] && len[k] < 3 * diameter_m * kCellSlack)
      throw Error(std::string(names[k]) + " = " + num(len[k]) +
                  ": a periodic axis must be at least 3 diameters long");
  }
  if (!(gravity_m_s2 >= 0)) throw Error("gravity_m_s2 = " + num(gravity_m_s2) + ": must be >= 0");
  for (int s = 0; s < 2; ++s)
    if (!(mass_kg[static_cast<std::size_t>(s)] > 0))
      throw Error("mass_kg[" + std::to_string(s) + "] = " + num(mass_kg[static_cast<std::size_t>(s)]) + ": must be > 0");
  if (!(inertia_factor > 0 && inertia_factor <= 1))
    throw Error("inertia_factor = " + num(inertia_factor) + ": must be in (0, 1]");
  check_law(pair_law[0], "pair_law[0-0]");
  check_law(pair_law[1], "pair_law[1-1]");
  check_law(pair_law[2], "pair_law[0-1]");
  check_law(wall_law, "wall_law");
  if (front_back_law) check_law(*front_back_law, "front_back_law");
  if (!(tc_s >= 0)) throw Error("tc_s = " + num(tc_s) + ": must be >= 0");
  if (!(drive.amplitude_m >= 0)) throw Error("drive.amplitude_m = " + num(drive.amplitude_m) + ": must be >= 0");
  if (!(drive.shake_hz >= 0)) throw Error("drive.shake_hz = " + num(drive.shake_hz) + ": must be >= 0");
  if (periodic[2] && drive.amplitude_m > 0)
    throw Error("drive.amplitude_m = " + num(drive.amplitude_m) + ": a periodic z axis has no base to shake");
  if (search == NeighborSearch::kAllPairs && (periodic[0] || periodic[1] || periodic[2]))
    throw Error("search = all pairs: the brute-force reference search supports walled boxes only");
  if (resort_every_events < -1)
    throw Error("resort_every_events = " + std::to_string(resort_every_events) +
                ": must be -1 (automatic), 0 (never) or a positive number of events");
}

Simulation::Simulation(SystemConfig cfg) : cfg_(std::move(cfg)) {
  cfg_.validate();
  cfg_.drive.gravity_m_s2 = cfg_.gravity_m_s2;
  drive_ = Drive(cfg_.drive);
  radius_ = 0.5 * cfg_.diameter_m;
  sigma_ = cfg_.diameter_m;
  queue_ = make_queue(cfg_.queue);
  box_len_ = {cfg_.length_m, cfg_.depth_m, cfg_.height_m};
  for (int k = 0; k < 3; ++k) {
    double lo = 0, len = box_len_[static_cast<std::size_t>(k)];
    if (k == 2 && !cfg_.periodic[2]) {
      // The base reaches down to -A_bp and the lid up to H + A_bp.
      const double a = drive_.amplitude_bp_m();
      lo = -a - sigma_;
      len = cfg_.height_m + 2 * a + 2 * sigma_;
    }
    int n = std::max(1, static_cast<int>(std::floor(len / (sigma_ * kCellSlack))));
    if (cfg_.search == NeighborSearch::kAllPairs) n = 1;
    ncell_[static_cast<std::size_t>(k)] = n;
    cell_lo_[static_cast<std::size_t>(k)] = lo;
    cell_size_[static_cast<std::size_t>(k)] = len / n;
  }
}

void Simulation::add_particle(Vec3 r, Vec3 v, Vec3 w, int species) {
  SHAKELAB_ASSERT(!started_);
  SHAKELAB_ASSERT(species == 0 || species == 1);
  for (int k = 0; k < 3; ++k)
    if (cfg_.periodic[static_cast<std::size_t>(k)]) {
      const double L = box_len_[static_cast<std::size_t>(k)];
      r[k] -= L * std::floor(r[k] / L);
    }
  Hot h;
  h.r = r;
  h.v = v;
  Cold c;
  c.w = w;
  c.species = species;
  id_.push_back(size());
  slot_.push_back(size());
  p_.push_back(h);
  pc_.push_back(c);
}

std::array<int, 3> Simulation::cell_of(Vec3 r) const {
  std::array<int, 3> c{};
  for (int k = 0; k < 3; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    const int i = static_cast<int>(std::floor((r[k] - cell_lo_[kk]) / cell_size_[kk]));
    c[kk] = std::clamp(i, 0, ncell_[kk] - 1);
  }
  return c;
}

void Simulation::clear_cells() {
  ncells_ = static_cast<std::size_t>(ncell_[0]) * ncell_[1] * ncell_[2];
  // Unused places hold slot 0 (harmless if copied). Room for the 64-byte alignment
  // of the first record and for scan_cells' copy of a record's places one int past
  // the last record.
  cell_store_.assign(ncells_ * kCellRec + 2 * kCellRec + 16, 0);
  const auto addr = reinterpret_cast<std::uintptr_t>(cell_store_.data());
  cell_skip_ = (64 - addr % 64) % 64 / sizeof(int);
  cell_pos_.assign(p_.size(), 0);
  cell_pool_.clear();
  cell_free_.clear();
}

void Simulation::link(int i) {
  if (cfg_.search != NeighborSearch::kCells) return;  // no cells: one list of everything is never read
  int* rec = cell_rec(cell_index(sc_[static_cast<std::size_t>(i)].cell));
  const int k = rec[0];
  // A cell is at least one diameter and less than two wide (see the constructor),
  // so it holds at most ~50 non-overlapping centres; kMaxCellCap leaves room.
  if (k == kMaxCellCap - 1)
    throw Error("cell lists: a cell of the " + std::to_string(ncell_[0]) + " x " + std::to_string(ncell_[1]) + " x " +
                std::to_string(ncell_[2]) + " grid holds more than " + std::to_string(kMaxCellCap - 1) +
                " particles (overlapping particles?)");
  if (k == kCellInline) {
    // The record is full: its places move to a spill block.
    int b = 0;
    if (!cell_free_.empty()) {
      b = cell_free_.back();
      cell_free_.pop_back();
    } else {
      b = static_cast<int>(cell_pool_.size() / kMaxCellCap);
      cell_pool_.resize(cell_pool_.size() + kMaxCellCap, 0);
    }
    std::copy(rec + 1, rec + 1 + kCellInline, cell_pool_.data() + static_cast<std::size_t>(b) * kMaxCellCap);
    rec[1] = b;
  }
  rec[0] = k + 1;
  cell_members(rec)[k] = i;
  cell_pos_[static_cast<std::size_t>(i)] = k;
}

void Simulation::unlink(int i) {
  if (cfg_.search != NeighborSearch::kCells) return;
  // The cell's last member takes i's place (the order within a cell is moot:
  // consider() is a total order).
  int* rec = cell_rec(cell_index(sc_[static_cast<std::size_t>(i)].cell));
  int* m = cell_members(rec);
  const int last = rec[0] - 1;
  const int moved = m[last];
  const int k = cell_pos_[static_cast<std::size_t>(i)];
  m[k] = moved;
  cell_pos_[static_cast<std::size_t>(moved)] = k;
  if (last == kCellInline) {
    // Back to three: the places return to the record and the block is freed.
    cell_free_.push_back(rec[1]);
    std::copy(m, m + kCellInline, rec + 1);
  }
  rec[0] = last;
}

void Simulation::start(double t0) {
  SHAKELAB_ASSERT(!started_);
  now_ = t0;
  for (auto& p : p_) p.t = t0;
  sc_.assign(p_.size(), Sched{});
  clear_cells();
  for (int i = 0; i < size(); ++i) {
    sc_[static_cast<std::size_t>(i)].cell = cell_of(p_[static_cast<std::size_t>(i)].r);
    link(i);
  }
  // Overlaps through the cell lists (O(N); check_state is the brute-force O(N^2) one).
  const double tol = 1e-9 * sigma_;
  int overlaps = 0, outside = check_walls(t0, tol);
  for (int i = 0; i < size() && cfg_.search == NeighborSearch::kCells; ++i) {
    const Hot& p = p_[static_cast<std::size_t>(i)];
    const std::array<int, 3>& cell = sc_[static_cast<std::size_t>(i)].cell;
    std::array<int, 3> lo{}, hi{};
    for (int k = 0; k < 3; ++k) {
      const auto kk = static_cast<std::size_t>(k);
      lo[kk] = cfg_.periodic[kk] ? cell[kk] - 1 : std::max(0, cell[kk] - 1);
      hi[kk] = cfg_.periodic[kk] ? cell[kk] + 1 : std::min(ncell_[kk] - 1, cell[kk] + 1);
    }
    for (int cz = lo[2]; cz <= hi[2]; ++cz)
      for (int cy = lo[1]; cy <= hi[1]; ++cy)
        for (int cx = lo[0]; cx <= hi[0]; ++cx) {
          const std::array<int, 3> c{(cx + ncell_[0]) % ncell_[0], (cy + ncell_[1]) % ncell_[1],
                                     (cz + ncell_[2]) % ncell_[2]};
          const std::size_t ci = cell_index(c);
          const int* rec = cell_rec(ci);
          const int* members = cell_members(rec);
          for (int k = 0; k < rec[0]; ++k) {
            const int j = members[k];
            if (j > i && norm2(min_image(p.r - p_[static_cast<std::size_t>(j)].r)) < (sigma_ - tol) * (sigma_ - tol))
              ++overlaps;
          }
        }
  }
  if (cfg_.search != NeighborSearch::kCells) overlaps = check_state(t0, tol).overlapping_pairs;
  if (overlaps > 0 || outside > 0)
    throw Error("initial configuration: " + std::to_string(overlaps) + " overlapping pairs, " +
                std::to_string(outside) + " particles outside the box");
  queue_->reset(size());
  started_ = true;
  init_resort();
  resort();
  for (int i = 0; i < size(); ++i) predict(i);
}

Vec3 Simulation::position_at(std::size_t i, double t) const {
  const Hot& p = p_[static_cast<std::size_t>(i)];
  const double dt = t - p.t;
  return {p.r.x + p.v.x * dt, p.r.y + p.v.y * dt, p.r.z + (p.v.z - 0.5 * cfg_.gravity_m_s2 * dt) * dt};
}

Vec3 Simulation::velocity_at(std::size_t i, double t) const {
  const Hot& p = p_[static_cast<std::size_t>(i)];
  return {p.v.x, p.v.y, p.v.z - cfg_.gravity_m_s2 * (t - p.t)};
}

void Simulation::advance(int i, double t) {
  Hot& p = p_[static_cast<std::size_t>(i)];
  p.r = position_at(static_cast<std::size_t>(i), t);
  p.v.z -= cfg_.gravity_m_s2 * (t - p.t);
  p.t = t;
}

Vec3 Simulation::min_image(Vec3 d) const {
  // Stored coordinates stay within a round-off of [0, L), so one shift suffices
  // (no division or floor in the pair loop).
  for (int k = 0; k < 3; ++k)
    if (cfg_.periodic[static_cast<std::size_t>(k)]) {
      const double L = box_len_[static_cast<std::size_t>(k)];
      if (d[k] > 0.5 * L) d[k] -= L;
      else if (d[k] < -0.5 * L) d[k] += L;
    }
  return d;
}

namespace {
// Keeps the earlier of best and (t, kind, partner); equal times are ordered by kind,
// then by partner: the wall or face code, or for pairs the partner's id (ids: slot ->
// id, given with every pair candidate), never its slot, so that the choice does not
// depend on where particles lie in memory.
inline void consider(Event& best, double t, EventKind kind, int partner, std::uint64_t count,
                     const int* ids = nullptr) {
  const bool take =
      t < best.t ||
      (t == best.t && t < kInf &&
       (kind < best.kind ||
        (kind == best.kind &&
         (kind == EventKind::kPair ? ids[partner] < ids[best.partner] : partner < best.partner))));
  if (take) {
    best.t = t;
    best.kind = kind;
    best.partner = partner;
    best.partner_count = count;
  }
}
}  // namespace

void Simulation::scan_cells(int i, double t, Vec3 r, Vec3 v, const std::array<int, 3>& lo,
                            const std::array<int, 3>& hi, Event& best) const {
  // The hot loop of the simulator: free flight of each neighbour to t, minimum
  // image, contact root. Wrapping and the minimum image use compares, not % or floor.
  const double g = cfg_.gravity_m_s2;
  const bool px = cfg_.periodic[0], py = cfg_.periodic[1], pz = cfg_.periodic[2];
  const double lx = box_len_[0], ly = box_len_[1], lz = box_len_[2];
  const double s2 = sigma_ * sigma_;
  auto wrap = [](int c, int n) { return c < 0 ? c + n : (c >= n ? c - n : c); };
  auto image = [](double d, double len) { return d > 0.5 * len ? d - len : (d < -0.5 * len ? d + len : d); };
  // Three passes (issue 14): the block's cells are copied into a buffer of slots
  // (each cell's three places are copied whole from its record, and the count added:
  // no loop whose length is the cell's occupancy, 0-2 here, which the branch
  // predictor missed at every cell), the neighbours' states are prefetched, so
  // that the cache misses of a block overlap instead of stalling one neighbour at
  // a time, then the contact times are computed. The rows' cells are prefetched
  // first. The order in which candidates are considered does not matter
  // (consider() is a total order).
  for (int cz = lo[2]; cz <= hi[2]; ++cz) {
    const int wz = wrap(cz, ncell_[2]);
    for (int cy = lo[1]; cy <= hi[1]; ++cy) {
      const int row = ncell_[0] * (wrap(cy, ncell_[1]) + ncell_[1] * wz);
      const auto c0 = static_cast<std::size_t>(row + wrap(lo[0], ncell_[0]));
      prefetch_row(c0);
    }
  }
  constexpr int kChunk = 64;
  constexpr int kBuf = kChunk + kMaxCellCap;  // a chunk and one more cell
  int buf[kBuf];
  int n = 0;
  // Contact times of a chunk in two passes (issue 14): the quadratic's coefficients
  // for every candidate without a data-dependent branch, keeping (by a branch-free
  // compaction) those approaching with a real root, b < 0 and disc >= 0 (about a
  // quarter); then the root only for those. The "apart and receding" test and
  // contact_time's cases were mispredicted about every other neighbour, and taking
  // sqrt and a division for every neighbour costs more than those mispredictions.
  // The root is contact_time(c, 2b, 2a) of pair_contact_time term by term (the
  // factors of 2 are exact), so the times are the same doubles as before: apart
  // (c > 0): 2c / (-2b + sqrt(disc)); overlapping and approaching: now.
  double cc[kBuf], bb[kBuf], dd[kBuf];
  int keep[kBuf];
  auto flush = [&] {
    for (int k = 0; k < n; ++k) __builtin_prefetch(&p_[static_cast<std::size_t>(buf[k])]);
    int m = 0;
    for (int k = 0; k < n; ++k) {
      const Hot& q = p_[static_cast<std::size_t>(buf[k])];
      const double dt = t - q.t;
      Vec3 dr{r.x - (q.r.x + q.v.x * dt), r.y - (q.r.y + q.v.y * dt), r.z - (q.r.z + (q.v.z - 0.5 * g * dt) * dt)};
      if (px) dr.x = image(dr.x, lx);
      if (py) dr.y = image(dr.y, ly);
      if (pz) dr.z = image(dr.z, lz);
      const Vec3 dv{v.x - q.v.x, v.y - q.v.y, v.z - (q.v.z - g * dt)};
      const double b2 = 2.0 * dot(dr, dv), c = norm2(dr) - s2, a2 = 2.0 * norm2(dv);
      const double disc = b2 * b2 - 2.0 * a2 * c;
      cc[m] = c;
      bb[m] = b2;
      dd[m] = disc;
      keep[m] = buf[k];
      m += (b2 < 0) & (disc >= 0) & (buf[k] != i);  // i lies in its own cell
    }
    for (int k = 0; k < m; ++k) {
      const int j = keep[k];
      const double dt = cc[k] > 0 ? 2.0 * cc[k] / (-bb[k] + std::sqrt(dd[k])) : 0.0;
      consider(best, t + dt, EventKind::kPair, j, p_[static_cast<std::size_t>(j)].count, id_.data());
    }
    n = 0;
  };
  for (int cz = lo[2]; cz <= hi[2]; ++cz) {
    const int wz = wrap(cz, ncell_[2]);
    for (int cy = lo[1]; cy <= hi[1]; ++cy) {
      const int wy = wrap(cy, ncell_[1]);
      const int row = ncell_[0] * (wy + ncell_[1] * wz);
      for (int cx = lo[0]; cx <= hi[0]; ++cx) {
        const auto c = static_cast<std::size_t>(row + wrap(cx, ncell_[0]));
        const int* rec = cell_rec(c);
        // Three places from the record (the count says how many are real), or
        // a spilled cell's block: rare, so the branch is predicted.
        const int cnt = rec[0];
        if (cnt <= kCellInline) [[likely]]
          std::memcpy(buf + n, rec + 1, kCellInline * sizeof(int));
        else
          std::memcpy(buf + n, cell_pool_.data() + static_cast<std::size_t>(rec[1]) * kMaxCellCap,
                      static_cast<std::size_t>(cnt) * sizeof(int));
        n += cnt;
        if (n >= kChunk) flush();
      }
    }
  }
  flush();
}

Event Simulation::next_crossing(int i, double t, Vec3 r, Vec3 v) const {
  Event best;
  if (cfg_.search != NeighborSearch::kCells) return best;
  const Sched& p = sc_[static_cast<std::size_t>(i)];
  // Axes without gravity (x, y; z too when g = 0): only the face ahead can be
  // reached, at contact_time(gap, -speed towards it, 0) = max(-gap / b, 0) for
  // b < 0 (0 when round-off has put the centre on the far side of the face), chosen
  // by selects instead of the sign branches the velocity makes unpredictable. Faces
  // are taken in increasing code with a strict <, so equal times keep the smaller
  // code as consider() does.
  double t_lin = kInf;
  int code_lin = -1;
  for (int k = 0; k < 3; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    if (ncell_[kk] == 1 && !cfg_.periodic[kk]) continue;
    const double lo_face = cell_lo_[kk] + p.cell[kk] * cell_size_[kk];
    const double hi_face = lo_face + cell_size_[kk];
    const bool up_ok = cfg_.periodic[kk] || p.cell[kk] < ncell_[kk] - 1;
    const bool down_ok = cfg_.periodic[kk] || p.cell[kk] > 0;
    if (k == 2 && cfg_.gravity_m_s2 != 0) {
      const double acc = -cfg_.gravity_m_s2;
      if (up_ok) consider(best, t + contact_time(hi_face - r[k], -v[k], -acc), EventKind::kCell, 2 * k + 1, 0);
      if (down_ok) consider(best, t + contact_time(r[k] - lo_face, v[k], acc), EventKind::kCell, 2 * k, 0);
      continue;
    }
    const bool up = v[k] > 0;
    const double c = up ? hi_face - r[k] : r[k] - lo_face;
    const double b = up ? -v[k] : v[k];
    const double dt = std::max(-c / b, 0.0);
    const double when = (b < 0) & (up ? up_ok : down_ok) ? t + dt : kInf;
    const bool take = when < t_lin;
    t_lin = take ? when : t_lin;
    code_lin = take ? 2 * k + (up ? 1 : 0) : code_lin;
  }
  if (code_lin >= 0) consider(best, t_lin, EventKind::kCell, code_lin, 0);
  return best;
}

void Simulation::predict(int i) {
  const double t = now_;
  const Sched& p = sc_[static_cast<std::size_t>(i)];
  const Vec3 r = position_at(static_cast<std::size_t>(i), t);
  const Vec3 v = velocity_at(static_cast<std::size_t>(i), t);
  Event best;
  // Pairs.
  if (cfg_.search == NeighborSearch::kAllPairs) {
    for (int j = 0; j < size(); ++j) {
      if (j == i) continue;
      const auto jj = static_cast<std::size_t>(j);
      const double dt = pair_contact_time(r - position_at(jj, t), v - velocity_at(jj, t), sigma_);
      if (dt < kInf) consider(best, t + dt, EventKind::kPair, j, p_[jj].count, id_.data());
    }
  } else {
    std::array<int, 3> lo{}, hi{};
    for (int k = 0; k < 3; ++k) {
      const auto kk = static_cast<std::size_t>(k);
      if (cfg_.periodic[kk]) {
        lo[kk] = p.cell[kk] - 1;
        hi[kk] = p.cell[kk] + 1;
      } else {
        lo[kk] = std::max(0, p.cell[kk] - 1);
        hi[kk] = std::min(ncell_[kk] - 1, p.cell[kk] + 1);
      }
    }
    scan_cells(i, t, r, v, lo, hi, best);
  }
  // Fixed side walls (the box moves only vertically, so their normal motion is nil).
  for (int k = 0; k < 2; ++k) {
    if (cfg_.periodic[static_cast<std::size_t>(k)]) continue;
    const double L = box_len_[static_cast<std::size_t>(k)];
    consider(best, t + contact_time(r[k] - radius_, v[k], 0.0), EventKind::kWall, 2 * k, 0);
    consider(best, t + contact_time(L - radius_ - r[k], -v[k], 0.0), EventKind::kWall, 2 * k + 1, 0);
  }
  // Base and lid: within the current drive segment (Drive::wall_contact_time: one
  // quadratic for the bi-parabola, a bracketed root for the sine).
  if (!cfg_.periodic[2]) {
    const double g = cfg_.gravity_m_s2;
    const bool moving = drive_.amplitude_bp_m() > 0 && drive_.shake_hz() > 0;
    if (moving) {
      const double t_seg = drive_.segment_end_s(drive_.segment(t));
      consider(best, drive_.wall_contact_time(t, r.z, v.z, g, radius_, false), EventKind::kWall, kBase, 0);
      consider(best, drive_.wall_contact_time(t, r.z, v.z, g, cfg_.height_m - radius_, true), EventKind::kWall,
               kLid, 0);
      consider(best, t_seg, EventKind::kSegment, 0, 0);
    } else {
      consider(best, t + contact_time(r.z - radius_, v.z, -g), EventKind::kWall, kBase, 0);
      consider(best, t + contact_time(cfg_.height_m - radius_ - r.z, -v.z, g), EventKind::kWall, kLid, 0);
    }
  }
  sc_[static_cast<std::size_t>(i)].ev = best;
  sc_[static_cast<std::size_t>(i)].cross = next_crossing(i, t, r, v);
  schedule(i);
}

double Simulation::next_event_time() const {
  if (p_.empty()) return drive_.period_end_s();
  return std::min(queue_->top_time(), drive_.period_end_s());
}

double Simulation::step() {
  SHAKELAB_ASSERT(started_);
  const double t_drive = drive_.period_end_s();
  const double t_ev = p_.empty() ? kInf : queue_->top_time();
  if (t_drive <= t_ev) {
    if (t_drive == kInf) return kInf;
    now_ = t_drive;
    drive_.advance_period();
    return now_;
  }
  process(next_slot());
  return now_;
}

bool Simulation::run_until(double t_stop, std::int64_t max_events) {
  SHAKELAB_ASSERT(started_);
  std::int64_t n = 0;
  for (;;) {
    const double t_drive = drive_.period_end_s();
    const double t_ev = p_.empty() ? kInf : queue_->top_time();
    if (t_drive <= t_ev && t_drive <= t_stop) {
      now_ = t_drive;
      drive_.advance_period();
      continue;
    }
    if (t_ev >= t_stop) break;
    if (max_events >= 0 && n >= max_events) return false;
    process(next_slot());
    ++n;
  }
  now_ = std::max(now_, t_stop);
  return true;
}

void Simulation::prefetch_next(int stage, int s) const {
  const auto ss = static_cast<std::size_t>(s);
  if (stage == 0) {
    __builtin_prefetch(&p_[ss]);
    __builtin_prefetch(&pc_[ss]);
    __builtin_prefetch(&sc_[ss]);
    queue_->prefetch(id_of(s), 0);
    return;
  }
  const Event& e = sc_[ss].cross.t <= sc_[ss].ev.t ? sc_[ss].cross : sc_[ss].ev;
  if (e.kind == EventKind::kPair) __builtin_prefetch(&p_[static_cast<std::size_t>(e.partner)]);
  prefetch_block(s);
}

void Simulation::prefetch_block(int s) const {
  if (cfg_.search != NeighborSearch::kCells) return;
  // The rows of cells slot s's prediction will scan (a row of three cells: two lines).
  const std::array<int, 3>& c = sc_[static_cast<std::size_t>(s)].cell;
  auto wrap = [](int q, int n) { return q < 0 ? q + n : (q >= n ? q - n : q); };
  const int x0 = cfg_.periodic[0] ? wrap(c[0] - 1, ncell_[0]) : std::max(0, c[0] - 1);
  for (int dz = -1; dz <= 1; ++dz) {
    const int z = c[2] + dz;
    if (!cfg_.periodic[2] && (z < 0 || z >= ncell_[2])) continue;
    for (int dy = -1; dy <= 1; ++dy) {
      const int y = c[1] + dy;
      if (!cfg_.periodic[1] && (y < 0 || y >= ncell_[1])) continue;
      const auto c0 = static_cast<std::size_t>(x0 + ncell_[0] * (wrap(y, ncell_[1]) + ncell_[1] * wrap(z, ncell_[2])));
      prefetch_row(c0);
    }
  }
}

void Simulation::process(int i) {
  const auto ii = static_cast<std::size_t>(i);
  // Prefetch (issue 14, third pass): while this event is processed, the data of the
  // event most likely to come next (the heap's runner-up) is brought into the cache,
  // in two steps since where its cells lie is known only once its state has arrived.
  // A hint only: nothing depends on whether it is the next one.
  const int next_id = prefetch_ ? queue_->likely_next() : -1;
  const int next = next_id >= 0 ? slot_[static_cast<std::size_t>(next_id)] : -1;
  if (next >= 0) prefetch_next(0, next);
  // Crossings first at equal times (the order is fixed, so runs stay deterministic).
  const Event e = sc_[ii].cross.t <= sc_[ii].ev.t ? sc_[ii].cross : sc_[ii].ev;
  // The partner's queue entry is updated after the collision (the calendar's: 16 B
  // by id, scattered over 1.6 MB at N = 10^5).
  if (prefetch_ && e.kind == EventKind::kPair) queue_->prefetch(id_of(e.partner), 0);
  now_ = e.t;
  ++stats_.events;
  switch (e.kind) {
    case EventKind::kPair:
      if (p_[static_cast<std::size_t>(e.partner)].count != e.partner_count) {
        ++stats_.stale;
        predict(i);
      } else {
        collide_pair(i, e.partner);
      }
      break;
    case EventKind::kWall: collide_wall(i, e.partner); break;
    case EventKind::kCell: cross_cell(i, e.partner); break;
    case EventKind::kSegment:
      ++stats_.segment_events;
      predict(i);
      break;
    case EventKind::kNone: SHAKELAB_ASSERT(false); break;
  }
  if (next >= 0) prefetch_next(1, next);
}

double Simulation::kinetic_energy(std::size_t i) const {
  const double m = cfg_.mass_kg[static_cast<std::size_t>(pc_[i].species)];
  return 0.5 * m * (norm2(p_[i].v) + cfg_.inertia_factor * radius_ * radius_ * norm2(pc_[i].w));
}

void Simulation::collide_pair(int i, int j) {
  // j's cells are scanned after i's: their lines arrive while i is predicted
  // (issue 14, fourth pass; only where the data outgrow the L2 cache).
  if (prefetch_) prefetch_block(j);
  advance(i, now_);
  advance(j, now_);
  const auto ii = static_cast<std::size_t>(i), jj = static_cast<std::size_t>(j);
  Hot& a = p_[ii];
  Hot& b = p_[jj];
  Cold& ac = pc_[ii];
  Cold& bc = pc_[jj];
  const Vec3 dr = min_image(a.r - b.r);
  const Vec3 n = (1.0 / std::sqrt(norm2(dr))) * dr;
  const bool tc = cfg_.tc_s > 0 && (now_ - ac.t_coll < cfg_.tc_s || now_ - bc.t_coll < cfg_.tc_s);
  const double ke_before = kinetic_energy(ii) + kinetic_energy(jj);
  const CollisionOutcome out =
      collide({&a.v, &ac.w, 1.0 / cfg_.mass_kg[static_cast<std::size_t>(ac.species)], radius_},
              {&b.v, &bc.w, 1.0 / cfg_.mass_kg[static_cast<std::size_t>(bc.species)], radius_}, n,
              cfg_.law(ac.species, bc.species), cfg_.inertia_factor, tc);
  stats_.pair_virial_J += dot(dr, out.impulse);
  stats_.pair_loss_J += ke_before - kinetic_energy(ii) - kinetic_energy(jj);
  ++stats_.pair_collisions;
  if (tc) ++stats_.tc_collisions;
  ++a.count;
  ++b.count;
  ac.t_coll = bc.t_coll = now_;
  if (on_collision) on_collision({now_, id_of(i), id_of(j), tc, out});
  if (prefetch_) queue_->prefetch(id_of(j), 1);  // its list neighbours, while i is predicted
  predict(i);
  predict(j);
}

void Simulation::collide_wall(int i, int wall) {
  advance(i, now_);
  const auto ii = static_cast<std::size_t>(i);
  Hot& a = p_[ii];
  Cold& ac = pc_[ii];
  static const Vec3 normals[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  const double vb = cfg_.periodic[2] ? 0.0 : drive_.v(now_);
  const double ab = cfg_.periodic[2] ? 0.0 : drive_.a(now_);
  double a_gap = 0.0;  // acceleration of the gap; negative presses the particle onto the wall
  if (wall == kBase) a_gap = -cfg_.gravity_m_s2 - ab;
  if (wall == kLid) a_gap = ab + cfg_.gravity_m_s2;
  const double floor_speed = cfg_.tc_s > 0 ? std::max(0.0, -a_gap) * 0.5 * cfg_.tc_s : 0.0;
  const bool tc = cfg_.tc_s > 0 && now_ - ac.t_coll < cfg_.tc_s;
  Vec3 dummy_w;
  const double ke_before = kinetic_energy(ii);
  const CollisionOutcome out =
      collide({&a.v, &ac.w, 1.0 / cfg_.mass_kg[static_cast<std::size_t>(ac.species)], radius_},
              {nullptr, &dummy_w, 0.0, 0.0}, normals[wall],
              (wall == kWallY0 || wall == kWallY1) && cfg_.front_back_law ? *cfg_.front_back_law : cfg_.wall_law,
              cfg_.inertia_factor, tc,
              floor_speed, {0, 0, vb});
  // The whole box moves with (0, 0, v_box): its force does work J . v_wall on the
  // particle (side walls too, through friction); what is lost is the kinetic energy
  // change in the wall's frame: J . v_wall - dKE_lab.
  const double work = out.impulse.z * vb;
  stats_.base_work_J += work;
  stats_.wall_loss_J += work - (kinetic_energy(ii) - ke_before);
  ++stats_.wall_collisions;
  if (wall == kBase) ++stats_.base_collisions;
  if (tc) ++stats_.tc_collisions;
  ++a.count;
  ac.t_coll = now_;
  if (on_collision) on_collision({now_, id_of(i), -1 - wall, tc, out});
  predict(i);
}

void Simulation::cross_cell(int i, int code) {
  const int k = code / 2;
  const auto kk = static_cast<std::size_t>(k);
  const bool up = code % 2 == 1;
  unlink(i);
  Hot& a = p_[static_cast<std::size_t>(i)];
  std::array<int, 3>& cell = sc_[static_cast<std::size_t>(i)].cell;
  int c = cell[kk] + (up ? 1 : -1);
  if (c < 0) {
    c = ncell_[kk] - 1;
    a.r[k] += box_len_[kk];
  } else if (c >= ncell_[kk]) {
    c = 0;
    a.r[k] -= box_len_[kk];
  }
  cell[kk] = c;
  link(i);
  ++stats_.cell_crossings;
  // The trajectory is unchanged, so the pending pair/wall event stays valid; only
  // the slab of cells that has come into the neighbourhood needs scanning.
  const double t = now_;
  const Vec3 r = position_at(static_cast<std::size_t>(i), t), v = velocity_at(static_cast<std::size_t>(i), t);
  std::array<int, 3> lo{}, hi{};
  bool empty = false;
  for (int q = 0; q < 3; ++q) {
    const auto qq = static_cast<std::size_t>(q);
    if (q == k) {
      lo[qq] = hi[qq] = cell[qq] + (up ? 1 : -1);
      if (!cfg_.periodic[qq] && (lo[qq] < 0 || lo[qq] >= ncell_[qq])) empty = true;
    } else if (cfg_.periodic[qq]) {
      lo[qq] = cell[qq] - 1;
      hi[qq] = cell[qq] + 1;
    } else {
      lo[qq] = std::max(0, cell[qq] - 1);
      hi[qq] = std::min(ncell_[qq] - 1, cell[qq] + 1);
    }
  }
  Event& best = sc_[static_cast<std::size_t>(i)].ev;
  if (!empty) scan_cells(i, t, r, v, lo, hi, best);
  sc_[static_cast<std::size_t>(i)].cross = next_crossing(i, t, r, v);
  schedule(i);
}

void Simulation::set_pair_law(int s1, int s2, const ContactLaw& law) {
  cfg_.pair_law[static_cast<std::size_t>(s1 == s2 ? s1 : 2)] = law;
}

void Simulation::rescale_velocities(double t, double factor) {
  SHAKELAB_ASSERT(started_ && t >= now_);
  now_ = t;
  for (int i = 0; i < size(); ++i) {
    advance(i, t);
    Hot& a = p_[static_cast<std::size_t>(i)];
    a.v = factor * a.v;
    pc_[static_cast<std::size_t>(i)].w = factor * pc_[static_cast<std::size_t>(i)].w;
    ++a.count;
  }
  for (int i = 0; i < size(); ++i) predict(i);
}

int Simulation::check_walls(double t, double tol_m) const {
  int bad = 0;
  for (int i = 0; i < size(); ++i) {
    const Vec3 r = position_at(static_cast<std::size_t>(i), t);
    for (int k = 0; k < 2; ++k) {
      if (cfg_.periodic[static_cast<std::size_t>(k)]) continue;
      if (radius_ - r[k] > tol_m || r[k] + radius_ - box_len_[static_cast<std::size_t>(k)] > tol_m) ++bad;
    }
    if (!cfg_.periodic[2]) {
      const double zb = drive_.z(t);
      if (zb + radius_ - r.z > tol_m || r.z + radius_ - zb - cfg_.height_m > tol_m) ++bad;
    }
  }
  return bad;
}

StateCheck Simulation::check_state(double t, double tol_m) const {
  StateCheck out;
  std::vector<Vec3> r(p_.size());
  for (std::size_t i = 0; i < r.size(); ++i) r[i] = position_at(i, t);
  auto note = [&](double depth, int& counter) {
    if (depth > tol_m) ++counter;
    out.max_overlap_m = std::max(out.max_overlap_m, depth);
  };
  for (std::size_t i = 0; i < r.size(); ++i) {
    for (std::size_t j = i + 1; j < r.size(); ++j) {
      const Vec3 d = min_image(r[i] - r[j]);
      const double d2 = norm2(d);
      if (d2 < sigma_ * sigma_) note(sigma_ - std::sqrt(d2), out.overlapping_pairs);
    }
    for (int k = 0; k < 2; ++k) {
      if (cfg_.periodic[static_cast<std::size_t>(k)]) continue;
      note(radius_ - r[i][k], out.wall_violations);
      note(r[i][k] + radius_ - box_len_[static_cast<std::size_t>(k)], out.wall_violations);
    }
    if (!cfg_.periodic[2]) {
      const double zb = drive_.z(t);
      note(zb + radius_ - r[i].z, out.wall_violations);
      note(r[i].z + radius_ - zb - cfg_.height_m, out.wall_violations);
    }
  }
  return out;
}

Particle Simulation::assemble(std::size_t k) const {
  Particle q;
  q.r = p_[k].r;
  q.v = p_[k].v;
  q.t = p_[k].t;
  q.count = p_[k].count;
  q.w = pc_[k].w;
  q.t_coll = pc_[k].t_coll;
  q.cell = sc_[k].cell;
  q.species = pc_[k].species;
  return q;
}

Particle Simulation::particle(int i) const { return assemble(slot(i)); }

Simulation::State Simulation::state() const {
  // By id, with pair partners as ids: the same whatever the memory order.
  State s{now_, {}, {}, {}, drive_.state(), stats_};
  const auto n = p_.size();
  s.particles.resize(n);
  s.events.resize(n);
  s.crossings.resize(n);
  for (std::size_t id = 0; id < n; ++id) {
    const std::size_t k = slot(static_cast<int>(id));
    s.particles[id] = assemble(k);
    s.events[id] = sc_[k].ev;
    if (s.events[id].kind == EventKind::kPair) s.events[id].partner = id_of(s.events[id].partner);
    s.crossings[id] = sc_[k].cross;
  }
  return s;
}

void Simulation::set_state(const State& s) {
  SHAKELAB_ASSERT(!started_ || s.particles.size() == p_.size());
  now_ = s.now;
  p_.resize(s.particles.size());
  pc_.resize(s.particles.size());
  sc_.resize(s.particles.size());
  for (std::size_t k = 0; k < p_.size(); ++k) {
    const Particle& q = s.particles[k];
    p_[k] = {q.r, q.v, q.t, q.count};
    pc_[k] = {q.w, q.t_coll, q.species};
    sc_[k] = {s.events[k], s.crossings[k], q.cell, static_cast<int>(k)};  // pair partners: ids = slots until resort()
  }
  drive_.set_state(s.drive);
  stats_ = s.stats;
  id_.resize(p_.size());
  slot_.resize(p_.size());
  for (int i = 0; i < size(); ++i) id_[static_cast<std::size_t>(i)] = slot_[static_cast<std::size_t>(i)] = i;
  queue_->reset(size());
  for (int i = 0; i < size(); ++i) schedule(i);
  started_ = true;
  init_resort();
  resort();
}

void Simulation::init_resort() {
  resort_every_ = cfg_.resort_every_events >= 0 ? cfg_.resort_every_events : 4 * static_cast<std::int64_t>(p_.size());
  // One cell (the brute-force search, or a box a cell wide): memory order is moot.
  if (ncell_[0] * ncell_[1] * ncell_[2] == 1 || cfg_.search != NeighborSearch::kCells) resort_every_ = 0;
  prefetch_ = p_.size() >= kPrefetchMinParticles;
  since_resort_ = 0;
}

int Simulation::next_slot() {
  if (resort_every_ > 0 && ++since_resort_ >= resort_every_) {
    resort();
    since_resort_ = 0;
  }
  return slot_[static_cast<std::size_t>(queue_->top())];
}

void Simulation::resort() {
  // Counting sort of the slots by cell index, stable in id order. Cells are numbered
  // x fastest, so the 3 x 3 x 3 block a prediction scans is nine runs of adjacent
  // slots, and a cell's list (rebuilt below in slot order) walks memory forwards.
  const std::size_t n = p_.size(), nc = static_cast<std::size_t>(ncell_[0]) * ncell_[1] * ncell_[2];
  std::vector<int> start(nc + 1, 0);
  for (std::size_t k = 0; k < n; ++k) ++start[cell_index(sc_[k].cell) + 1];
  for (std::size_t c = 0; c < nc; ++c) start[c + 1] += start[c];
  std::vector<int> new_of_old(n);
  for (std::size_t id = 0; id < n; ++id) {
    const std::size_t old = slot(static_cast<int>(id));
    new_of_old[old] = start[cell_index(sc_[old].cell)]++;
  }
  std::vector<Hot> p(n);
  std::vector<Cold> pc(n);
  std::vector<Sched> sc(n);
  for (std::size_t old = 0; old < n; ++old) {
    const auto k = static_cast<std::size_t>(new_of_old[old]);
    p[k] = p_[old];
    pc[k] = pc_[old];
    sc[k] = sc_[old];
    if (sc[k].ev.kind == EventKind::kPair) sc[k].ev.partner = new_of_old[static_cast<std::size_t>(sc[k].ev.partner)];
    slot_[static_cast<std::size_t>(id_[old])] = static_cast<int>(k);
  }
  p_.swap(p);
  pc_.swap(pc);
  sc_.swap(sc);
  for (std::size_t id = 0; id < n; ++id) {
    id_[slot(static_cast<int>(id))] = static_cast<int>(id);
    sc_[slot(static_cast<int>(id))].id = static_cast<int>(id);
  }
  clear_cells();
  for (int k = 0; k < static_cast<int>(n); ++k) link(k);
}

}  // namespace shakelab::sim
