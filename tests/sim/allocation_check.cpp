// After its first step, ClosedLoop::step allocates nothing on the heap for the paper's
// scenarios (paper-formation-los / -nlos, ranging and bearing, the paper's estimation model),
// including the simulator's per-step bookkeeping (RMSE, separation, clearance). Its own binary:
// it replaces malloc and the global operator new to count allocations.
#include <gtest/gtest.h>

#include <cstdlib>
#include <new>
#include <string>

#include "skein/io/scenario.h"
#include "skein/sim/simulator.h"

#if defined(__SANITIZE_ADDRESS__)
#define SKEIN_COUNTS_ALLOCATIONS 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SKEIN_COUNTS_ALLOCATIONS 0
#endif
#endif
#ifndef SKEIN_COUNTS_ALLOCATIONS
#define SKEIN_COUNTS_ALLOCATIONS 1
#endif

namespace {
thread_local bool counting = false;
thread_local long allocations = 0;
}  // namespace

#if SKEIN_COUNTS_ALLOCATIONS
// glibc's allocator under its internal names; Eigen allocates through malloc, the standard
// library through operator new, so both are counted here.
extern "C" void* __libc_malloc(std::size_t);
extern "C" void* __libc_calloc(std::size_t, std::size_t);
extern "C" void* __libc_realloc(void*, std::size_t);
extern "C" void* __libc_memalign(std::size_t, std::size_t);

extern "C" void* malloc(std::size_t size) {
  if (counting) ++allocations;
  return __libc_malloc(size);
}
extern "C" void* calloc(std::size_t n, std::size_t size) {
  if (counting) ++allocations;
  return __libc_calloc(n, size);
}
extern "C" void* realloc(void* p, std::size_t size) {
  if (counting) ++allocations;
  return __libc_realloc(p, size);
}
extern "C" void* aligned_alloc(std::size_t alignment, std::size_t size) {
  if (counting) ++allocations;
  return __libc_memalign(alignment, size);
}
extern "C" int posix_memalign(void** out, std::size_t alignment, std::size_t size) {
  if (counting) ++allocations;
  *out = __libc_memalign(alignment, size);
  return *out ? 0 : ENOMEM;
}

void* operator new(std::size_t size) {
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
#endif

namespace skein {
namespace {

Scenario paper(const std::string& name, SensingModel model) {
  Scenario s = load_scenario(std::string(SKEIN_SOURCE_DIR) + "/scenarios/" + name + ".yaml");
  s.sensing.model = model;
  return s;
}

struct Count {
  long allocations = 0;  ///< over the steps after the first
  int steps = 0;         ///< those steps
  int constrained = 0;   ///< of which with an activated d_S or d_O constraint
  int floored = 0;       ///< of which with an indefinite J (the eigenvalue floor)
};

/// Allocations of the steps after the first, with the per-step bookkeeping of simulate().
Count allocations_after_first_step(const Scenario& s) {
  ClosedLoop loop(s, 0);
  std::vector<double> e2(static_cast<std::size_t>(s.uav_count()));
  double sep_min = 1e300;
  loop.step();
  Count count;
  while (!loop.done()) {
    const int activated = loop.control_stats().activated;
    allocations = 0;
    counting = true;
    loop.step();
    const StepMetrics m = step_metrics(loop, e2.data());
    counting = false;
    sep_min = std::min(sep_min, m.min_separation_m);
    count.allocations += allocations;
    ++count.steps;
    if (loop.control_stats().activated != activated) ++count.constrained;
    if (loop.unobservable()) ++count.floored;
  }
  EXPECT_GT(sep_min, 0.0);
  return count;
}

// Every step after the first, the constrained ones (the controller's active-set projection)
// and those with an indefinite J (the eigenvalue floor) included.
TEST(ClosedLoopAllocations, NoneAfterTheFirstStep) {
  if (!SKEIN_COUNTS_ALLOCATIONS) GTEST_SKIP() << "the sanitizer replaces malloc and operator new itself";
  // The counter sees allocations at all (else a zero would prove nothing).
  counting = true;
  allocations = 0;
  { std::vector<double> v(10); }
  counting = false;
  ASSERT_GT(allocations, 0);
  int constrained = 0, floored = 0;
  for (const char* name : {"paper-formation-los", "paper-formation-nlos"})
    for (SensingModel model : {SensingModel::ranging, SensingModel::bearing})
      for (ControlPolicy policy : {ControlPolicy::paper, ControlPolicy::guarded}) {
        Scenario s = paper(name, model);
        s.control.policy = policy;
        ASSERT_EQ(s.simulation.estimator, EstimatorKind::paper) << name;
        const Count c = allocations_after_first_step(s);
        const char* m = model == SensingModel::ranging ? "ranging" : "bearing";
        EXPECT_EQ(c.steps, s.simulation.steps - 1) << name << ", " << m;
        EXPECT_EQ(c.allocations, 0) << name << ", " << m << ", " << to_string(policy) << " (" << c.steps
                                    << " steps, " << c.constrained << " constrained, " << c.floored << " floored)";
        constrained += c.constrained;
        floored += c.floored;
      }
  // Both paths that once allocated were exercised.
  EXPECT_GT(constrained, 0);
  EXPECT_GT(floored, 0);
}

}  // namespace
}  // namespace skein
