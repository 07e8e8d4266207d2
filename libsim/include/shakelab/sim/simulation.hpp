#pragma once
// Event-driven simulation of rough inelastic hard spheres in a vertically vibrated
// box (DynamO-like structure): free flight and contact roots in dynamics.hpp; event
// sources (pairs, fixed side walls, the vibrating base and lid, cell crossings,
// drive segment boundaries) each with a predict and an apply step below; a
// scheduler with cell lists and an event calendar (event_queue.hpp) that holds one
// entry per particle and drops stale events by per-particle collision counters.
//
// Geometry (lab frame, SI): x in [0, L] (side walls at 0 and L, or periodic),
// y in [0, D] (front wall y = 0, back wall y = D, or periodic), z in
// [z_box(t), z_box(t) + H] with the base at z_box(t) (Drive) and a lid at H above
// it (or periodic in z, without base and lid, for bulk tests). Gravity is -g z.
//
// Particle states are updated lazily: each particle stores its state at its own
// last event time and is moved only when it takes part in an event. position()
// and velocity() give the free-flight state at any later time without changing
// anything, so observers never perturb the run.
//
// Inelastic collapse: the TC model (Luding & McNamara, Granular Matter 1, 113,
// 1998): a collision of a particle whose previous collision was less than tc_s
// ago is elastic and smooth. Resting contacts: after a wall/base collision the
// normal separation speed is raised to at least |a_gap| tc_s / 2, a_gap being the
// gap's acceleration pressing the particle onto the wall, so that a ball resting
// on the base makes micro-bounces spaced about tc_s apart instead of an infinite
// sequence of ever shorter ones. Both are off when tc_s = 0.
//
// Not thread-safe; one Simulation per thread.
#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "shakelab/sim/collision.hpp"
#include "shakelab/sim/dynamics.hpp"
#include "shakelab/sim/event_queue.hpp"

namespace shakelab::sim {

enum class NeighborSearch { kCells, kAllPairs };

struct SystemConfig {
  double length_m = 0.1;   // L, along x
  double depth_m = 5.5e-3; // D, along y
  double height_m = 0.08;  // H, base to lid
  std::array<bool, 3> periodic{false, false, false};
  double gravity_m_s2 = 9.81;
  DriveConfig drive;
  double diameter_m = 1e-3;                // all particles
  std::array<double, 2> mass_kg{1.309e-6, 4.006e-6};  // species 0 (glass), 1 (steel)
  double inertia_factor = 0.4;             // I / (m R^2): 2/5 for solid spheres
  std::array<ContactLaw, 3> pair_law{};    // 0: species 0-0, 1: 1-1, 2: 0-1
  ContactLaw wall_law{};                   // side walls, base and lid
  // Front/back walls (y = 0, y = D), the glass plates a camera looks through; unset:
  // wall_law. Separate so that their friction can differ from the base's (issue 10).
  std::optional<ContactLaw> front_back_law;
  double tc_s = 0.0;                       // TC model duration; 0 = off
  // The calendar queue (issue 14, fifth pass: faster than the heap at every N
  // measured, 200 to 10^5); every kind gives the same event order, so a run is
  // bit-identical for any of them.
  QueueKind queue = QueueKind::kCalendar;
  NeighborSearch search = NeighborSearch::kCells;
  // Particles are re-sorted in memory in cell order every this many events, so that
  // the neighbours a prediction scans lie close together (issue 14). Invisible in
  // every result: particles keep their index (id), every tie-break uses it, so a run
  // is bit-identical for any value. -1 = automatic (every 4 N events), 0 = never.
  std::int64_t resort_every_events = -1;
  // Throws shakelab::Error naming the field and value.
  void validate() const;
  const ContactLaw& law(int s1, int s2) const { return pair_law[s1 == s2 ? s1 : 2]; }
};

// A particle's complete state, as Simulation::particle() and State give it. Inside
// the simulator these fields live in three arrays (Simulation::Hot, Sched, Cold: issue 14).
struct alignas(64) Particle {
  Vec3 r, v;                // at time t
  double t = 0;             // time of the stored state
  std::uint64_t count = 0;  // collision counter (stale-event detection)
  Vec3 w;                   // angular velocity (constant in flight)
  double t_coll = -kInf;    // time of the last collision (TC model)
  std::array<int, 3> cell{0, 0, 0};
  int species = 0;
};

enum class EventKind : std::uint8_t { kNone = 0, kPair, kWall, kCell, kSegment };
// Walls: 0, 1 = x low/high, 2, 3 = y low/high, 4 = base, 5 = lid.
enum Wall : int { kWallX0 = 0, kWallX1, kWallY0, kWallY1, kBase, kLid };

struct Event {
  double t = kInf;
  std::uint64_t partner_count = 0;
  std::int32_t partner = -1;  // pair: particle; wall: Wall; cell: 2 * axis + (1 if up)
  EventKind kind = EventKind::kNone;
};

struct Stats {
  std::int64_t events = 0;           // processed events of every kind
  std::int64_t pair_collisions = 0;
  std::int64_t wall_collisions = 0;  // side walls, base and lid
  std::int64_t base_collisions = 0;
  std::int64_t tc_collisions = 0;    // elastic by the TC rule (pairs and walls)
  std::int64_t cell_crossings = 0;
  std::int64_t stale = 0;
  std::int64_t segment_events = 0;
  double pair_virial_J = 0.0;  // sum over pair collisions of r_ij . J_i (J s m ... units kg m^2/s)
  // Energy budget (J, sums over collisions; kinetic energy incl. rotation):
  double base_work_J = 0.0;  // work of the moving box (base, lid, side walls) on the particles: sum J_z v_box
  double wall_loss_J = 0.0;  // kinetic energy lost at wall/base/lid collisions, in the wall's frame (>= 0)
  double pair_loss_J = 0.0;  // kinetic energy lost at pair collisions (>= 0)
};

// What the state checker found.
struct StateCheck {
  int overlapping_pairs = 0;
  int wall_violations = 0;
  double max_overlap_m = 0.0;  // largest sigma - |r_ij| or wall penetration
};

// A processed collision, for observers and tests.
struct CollisionRecord {
  double t;
  int i, j;  // j = -1 - wall for walls
  bool tc;
  CollisionOutcome outcome;
};

class Simulation {
 public:
  explicit Simulation(SystemConfig cfg);
  // Particles are added before start(). Positions must be inside the box and not
  // overlapping (checked by start()).
  void add_particle(Vec3 r, Vec3 v, Vec3 w, int species);
  // Builds the cell lists and predicts every particle's events at time t0.
  void start(double t0 = 0.0);

  int size() const { return static_cast<int>(p_.size()); }
  double time() const { return now_; }
  const SystemConfig& config() const { return cfg_; }
  const Drive& drive() const { return drive_; }
  const Stats& stats() const { return stats_; }
  // Particle i is the i-th added (its id): ids never change, whatever the order the
  // particles lie in memory (slots, re-sorted from time to time; see
  // SystemConfig::resort_every_events). A copy: the fields are stored apart inside.
  Particle particle(int i) const;
  double mass(int i) const { return cfg_.mass_kg[static_cast<std::size_t>(pc_[slot(i)].species)]; }
  double radius() const { return radius_; }
  // Cells of the cell lists along x, y, z (for validating restored states).
  std::array<int, 3> cell_counts() const { return ncell_; }
  // Where particle i lies in memory now (0 .. size() - 1; diagnostics and tests).
  int memory_slot(int i) const { return slot_[static_cast<std::size_t>(i)]; }

  // Free-flight state at time t >= the particle's stored time (no side effects).
  Vec3 position(int i, double t) const { return position_at(slot(i), t); }
  Vec3 velocity(int i, double t) const { return velocity_at(slot(i), t); }
  Vec3 angular_velocity(int i) const { return pc_[slot(i)].w; }
  double box_z(double t) const { return drive_.z(t); }

  // Processes every event with time < t_stop (drive period changes included),
  // then sets time() = t_stop. Returns false if max_events were processed first.
  bool run_until(double t_stop, std::int64_t max_events = -1);
  // Processes exactly one event (or a drive period change). Returns its time.
  double step();
  double next_event_time() const;

  // Changes collision laws on the fly (predictions do not depend on them).
  void set_pair_law(int s1, int s2, const ContactLaw& law);
  void set_wall_law(const ContactLaw& law) { cfg_.wall_law = law; }
  void set_tc(double tc_s) { cfg_.tc_s = tc_s; }
  // Rescales all velocities and spins at time t (brings particles to t first).
  void rescale_velocities(double t, double factor);

  // Overlaps and wall penetrations deeper than tol_m at time t (brute force).
  StateCheck check_state(double t, double tol_m) const;

  std::function<void(const CollisionRecord&)> on_collision;  // optional observer

  // Complete state for checkpoints: restoring it continues bit-identically.
  struct State {
    double now = 0;
    std::vector<Particle> particles;
    std::vector<Event> events;     // per particle: earliest pair / wall / segment event
    std::vector<Event> crossings;  // per particle: next cell crossing
    Drive::State drive;
    Stats stats;
  };
  State state() const;
  void set_state(const State& s);  // after construction with the same config

 private:
  // Internally every per-particle array (p_, sc_, pc_, the cell lists) is indexed
  // by slot, the particle's place in memory, and pair events name their partner by
  // slot; id_ and slot_ map between slots and the public ids. The event queue is
  // keyed by id, and every tie between equal event times is broken by id, so the
  // order of events does not depend on where particles lie in memory.
  std::size_t slot(int id) const { return static_cast<std::size_t>(slot_[static_cast<std::size_t>(id)]); }
  int id_of(int s) const { return id_[static_cast<std::size_t>(s)]; }
  std::size_t cell_index(const std::array<int, 3>& c) const {
    return static_cast<std::size_t>(c[0] + ncell_[0] * (c[1] + ncell_[1] * c[2]));
  }
  std::array<int, 3> cell_of(Vec3 r) const;
  // Arguments named i, j below are slots.
  Vec3 position_at(std::size_t i, double t) const;
  Vec3 velocity_at(std::size_t i, double t) const;
  void clear_cells();  // empty cells for every particle
  void link(int i);
  void unlink(int i);
  void advance(int i, double t);  // moves the stored state to time t
  Vec3 min_image(Vec3 d) const;
  int check_walls(double t, double tol_m) const;  // particles outside the box
  void predict(int i);            // all events of i at now_; updates the queue
  // Pair events of i with the particles in cells [lo, hi] (wrapped where periodic).
  void scan_cells(int i, double t, Vec3 r, Vec3 v, const std::array<int, 3>& lo, const std::array<int, 3>& hi,
                  Event& best) const;
  Event next_crossing(int i, double t, Vec3 r, Vec3 v) const;
  void schedule(int i) {
    const auto ii = static_cast<std::size_t>(i);
    queue_->set(sc_[ii].id, std::min(sc_[ii].ev.t, sc_[ii].cross.t));
  }
  // Slot of the particle whose event is next; re-sorts first when it is time to.
  int next_slot();
  // Re-sorts the slots in cell order (stable: within a cell by id) and rebuilds
  // the cell lists; changes nothing that any result depends on.
  void resort();
  void init_resort();  // resort_every_ from the config and the particle count
  void process(int i);
  // Prefetches slot s's state and events (stage 0), then its partner and the cells its
  // prediction scans (stage 1, once the state is in the cache).
  void prefetch_next(int stage, int s) const;
  void prefetch_block(int s) const;  // the cells slot s's prediction scans
  Particle assemble(std::size_t k) const;  // slot k's state as one record
  double kinetic_energy(std::size_t i) const;  // slot i: translation + rotation at the stored state
  void collide_pair(int i, int j);
  void collide_wall(int i, int wall);
  void cross_cell(int i, int code);

  SystemConfig cfg_;
  Drive drive_;
  double radius_ = 0, sigma_ = 0, now_ = 0;
  // Particle data by slot in three arrays (issue 14, third pass): what the pair scan
  // reads of every neighbour (Hot: r, v, t, count, one 64-byte line); what every event
  // reads and writes of its particle (Sched: its two pending events, cell and id, one
  // line); what only collisions need (Cold). The scanned data are half the size they
  // were in one record (6.4 MB instead of 12.8 MB at N = 10^5), and an event's own
  // bookkeeping is one line instead of four scattered ones.
  struct alignas(64) Hot {
    Vec3 r, v;
    double t = 0;
    std::uint64_t count = 0;
  };
  struct alignas(64) Sched {
    Event ev;     // earliest pair / wall / segment event; pair partner: a slot
    Event cross;  // next cell crossing
    std::array<int, 3> cell{0, 0, 0};
    int id = 0;   // = id_[slot], next to the events the queue is updated from
  };
  struct Cold {
    Vec3 w;
    double t_coll = -kInf;
    int species = 0;
  };
  std::vector<Hot> p_;            // by slot
  std::vector<Cold> pc_;          // by slot
  std::vector<Sched> sc_;         // by slot
  static_assert(sizeof(Sched) == 64, "Sched: one cache line");
  std::vector<int> id_, slot_;    // slot -> id, id -> slot
  std::int64_t resort_every_ = 0, since_resort_ = 0;
  // Prefetch the next event's data (process()): only where the per-particle data
  // outgrow the L2 cache; below that the hints cost more than they save.
  bool prefetch_ = false;
  std::unique_ptr<EventQueue> queue_;  // keyed by id
  Stats stats_;
  // Cell lists: fixed lab-frame grid covering every reachable position.
  std::array<int, 3> ncell_{1, 1, 1};
  std::array<double, 3> cell_lo_{0, 0, 0}, cell_size_{1, 1, 1}, box_len_{1, 1, 1};
  // Cell lists as arrays (issue 14): cell c is a record of kCellRec = 4 ints at
  // cell_rec(c), its count followed by up to three slots (session 8: 16 bytes, four
  // records to a 64-byte line, the first record starting a line, so that a row of
  // three cells, what a scan reads at once, is one line or two (1.5 on average)
  // instead of always two with the 8-int records of the fourth pass, and the whole
  // grid half the memory: 2.7 MB at N = 10^5). At phi = 0.3 a cell (about one
  // diameter wide) holds 0.6 centres on average and more than three rarely; such a
  // cell spills: its record keeps the count, its second int names a block of
  // kMaxCellCap places in cell_pool_ that then holds all its slots, and the places
  // move back into the record when the count falls to three. cell_pos_[slot] is the
  // slot's place in its cell's list (record or block).
  static constexpr int kCellRec = 4;
  static constexpr int kCellInline = kCellRec - 1;
  static constexpr int kMaxCellCap = 64;
  std::size_t ncells_ = 0;
  std::vector<int> cell_store_, cell_pos_;
  std::vector<int> cell_pool_, cell_free_;  // spill blocks of kMaxCellCap places; free block numbers
  std::size_t cell_skip_ = 0;  // cell_store_[cell_skip_] starts a 64-byte line
  int* cell_rec(std::size_t c) { return cell_store_.data() + cell_skip_ + c * kCellRec; }
  const int* cell_rec(std::size_t c) const { return cell_store_.data() + cell_skip_ + c * kCellRec; }
  // The slots of the cell whose record is rec (rec[0] of them).
  const int* cell_members(const int* rec) const {
    return rec[0] <= kCellInline ? rec + 1 : cell_pool_.data() + static_cast<std::size_t>(rec[1]) * kMaxCellCap;
  }
  int* cell_members(int* rec) {
    return rec[0] <= kCellInline ? rec + 1 : cell_pool_.data() + static_cast<std::size_t>(rec[1]) * kMaxCellCap;
  }
  // Prefetches the records of cells c0, c0 + 1, c0 + 2 (a row of a 3 x 3 x 3 block:
  // 48 bytes, the first and last line).
  void prefetch_row(std::size_t c0) const {
    const int* r = cell_rec(c0);
    __builtin_prefetch(r);
    __builtin_prefetch(r + 3 * kCellRec - 1);
  }
  bool started_ = false;
};

}  // namespace shakelab::sim
