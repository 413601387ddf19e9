// What the Python face of the engine shares: boost.python through eigenpy (as
// Pinocchio's own bindings are, so that the engine takes the very pin.Model,
// pin.FrameAnchorConstraintModel and pin.GeometryModel objects of Python), a
// GIL guard, and one helper that exposes the fields of a result.
//
// Bindings hold no algorithm: they convert Python objects to the plain types
// of include/lkm, release the GIL around each operation and return results.

#pragma once

#include <pinocchio/fwd.hpp>

#include <memory>
#include <utility>
#include <vector>

#include <boost/python.hpp>
#include <eigenpy/eigenpy.hpp>

#include "lkm/engine.hpp"

namespace lkm {
namespace python {

namespace bp = boost::python;

typedef bp::class_<Engine, std::shared_ptr<Engine>, boost::noncopyable> EngineClass;

// The GIL released for the guard's lifetime (the engine's operations take their own lock).
class ReleaseGIL {
 public:
  ReleaseGIL() : state_(PyEval_SaveThread()) {}
  ~ReleaseGIL() { PyEval_RestoreThread(state_); }
  ReleaseGIL(const ReleaseGIL&) = delete;
  ReleaseGIL& operator=(const ReleaseGIL&) = delete;

 private:
  PyThreadState* state_;
};

// without_gil<&Class::method> (or <&function>): the same call with the GIL
// released while it runs; its arguments are converted before, its result after.
template <auto F>
struct WithoutGIL;
template <class C, class R, class... A, R (C::*F)(A...)>
struct WithoutGIL<F> {
  static R call(C& self, A... args) {
    ReleaseGIL released;
    return (self.*F)(std::forward<A>(args)...);
  }
};
template <class R, class... A, R (*F)(A...)>
struct WithoutGIL<F> {
  static R call(A... args) {
    ReleaseGIL released;
    return F(std::forward<A>(args)...);
  }
};
template <auto F>
constexpr auto without_gil = &WithoutGIL<F>::call;

// Read-only attributes of a result, given as name, member pairs: each returns
// a copy (Eigen members as new NumPy arrays).
template <class Cls>
void readonly(Cls&) {}
template <class Cls, class M, class... Rest>
void readonly(Cls& cls, const char* name, M member, Rest... rest) {
  cls.add_property(name, bp::make_getter(member, bp::return_value_policy<bp::return_by_value>()));
  readonly(cls, rest...);
}

// Read-write attributes, the same way.
template <class Cls>
void readwrite(Cls&) {}
template <class Cls, class M, class... Rest>
void readwrite(Cls& cls, const char* name, M member, Rest... rest) {
  cls.add_property(name, bp::make_getter(member, bp::return_value_policy<bp::return_by_value>()),
                   bp::make_setter(member));
  readwrite(cls, rest...);
}

// The ints of a Python sequence (a TypeError for anything else).
std::vector<int> to_ints(const bp::object& sequence);

// The optional array of a Python argument that may be None.
struct Optional {
  explicit Optional(const bp::object& value) : given(!value.is_none()) {
    if (given) array = bp::extract<VecX>(value)();
  }
  const VecX* get() const { return given ? &array : nullptr; }
  bool given;
  VecX array;
};

void expose_settings();
void expose_results();
void expose_model();
EngineClass expose_engine();
void expose_tracker();
void expose_branch(EngineClass& engine);
void expose_dynamics(EngineClass& engine);

}  // namespace python
}  // namespace lkm
