// The tracker's Python face: it keeps its engine alive and locks it per call.

#include "expose.hpp"
#include "lkm/tracker.hpp"

namespace lkm {
namespace python {

namespace {

struct TrackerHandle {
  std::shared_ptr<Engine> engine;
  std::unique_ptr<Tracker> tracker;
  double start_sigma = 0.0;
  Clearance start_clearance;  // measured at the start (infinite without interference checks)

  TrackResult run(const RowMatX& path, int first, int last) {
    if (path.cols() != engine->n() - 6 || !path.allFinite())
      throw std::invalid_argument("(T, n - 6) finite path needed");
    if (first < 0 || last > path.rows() || first > last) throw std::out_of_range("rows");
    Engine::Lock lock(*engine);
    return tracker->run(path, first, last);
  }
  VecX angles() {
    Engine::Lock lock(*engine);
    return tracker->angles;
  }
};

std::shared_ptr<TrackerHandle> make_tracker(const std::shared_ptr<Engine>& engine,
                                            const VecX& start, bool check_interference) {
  auto handle = std::make_shared<TrackerHandle>();
  handle->engine = engine;
  ReleaseGIL released;
  Engine::Lock lock(*engine);
  handle->tracker.reset(new Tracker(*engine, engine->check(start), check_interference));
  handle->start_sigma = handle->tracker->sigma;
  handle->start_clearance = handle->tracker->clearance;
  return handle;
}

}  // namespace

void expose_tracker() {
  bp::class_<TrackerHandle, std::shared_ptr<TrackerHandle>, boost::noncopyable> tracker("Tracker",
                                                                                       bp::no_init);
  tracker
      .def("run", without_gil<&TrackerHandle::run>,
           (bp::arg("self"), bp::arg("path"), bp::arg("first"), bp::arg("last")),
           "Track rows first..last-1 of a (T, n - 6) path of active angles.")
      .add_property("angles", without_gil<&TrackerHandle::angles>);
  readonly(tracker, "start_sigma", &TrackerHandle::start_sigma, "start_clearance",
           &TrackerHandle::start_clearance);

  bp::def("tracker", &make_tracker, (bp::arg("engine"), bp::arg("start"), bp::arg("check_interference")),
          "A continuation from a closed configuration (see Tracker.run).");
}

}  // namespace python
}  // namespace lkm
