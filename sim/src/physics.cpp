// Collision tests and ray casts on Bullet's collision world: Bullet's bounding-volume
// tree finds the candidates, box-box contacts come from Bullet, ray distances are exact.
#include "mlr/sim/physics.h"

#include <btBulletCollisionCommon.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace mlr::sim {
namespace {

// a ray is tested against every box whose bounding box comes within this distance of
// it, so that a bounding box rounded to float never hides a box the ray just grazes
constexpr btScalar kRayPadM = 1e-3f;

// a number as a person would write it (std::to_string says -0.000000 for -1e-9)
std::string number(double value) {
  std::ostringstream text;
  text << value;
  return text.str();
}

std::string describe_extents(const Box& box) {
  return "(" + number(box.hx) + ", " + number(box.hy) + ", " + number(box.hz) + ")";
}

bool finite(const Box& box) {
  for (double v : {box.cx, box.cy, box.cz, box.hx, box.hy, box.hz, box.yaw}) {
    if (!std::isfinite(v)) return false;
  }
  return true;
}

// `what` names the box ("Physics: obstacle", 3); the message is made only on failure,
// since parts are checked on every call
void check_box(const Box& box, const char* what, size_t index) {
  if (finite(box) && box.hx > 0 && box.hy > 0 && box.hz > 0) return;
  std::string name = what;
  name += ' ';
  name += std::to_string(index);
  if (!finite(box)) throw std::invalid_argument(name + " has a coordinate that is not finite");
  if (!(box.hx > 0 && box.hy > 0 && box.hz > 0)) {
    throw std::invalid_argument(name + " has half extents " + describe_extents(box) + ", expected each > 0");
  }
}

// a yawed box's pose in Bullet's float, rotated in double first
btTransform box_transform(double cx, double cy, double cz, double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  const btMatrix3x3 basis(btScalar(c), btScalar(-s), 0, btScalar(s), btScalar(c), 0, 0, 0, 1);
  return btTransform(basis, btVector3(btScalar(cx), btScalar(cy), btScalar(cz)));
}

struct Obstacle {
  Box box;
  double cos_yaw = 1, sin_yaw = 0;
  bool enabled = true;
  bool in_world = false;
  std::unique_ptr<btBoxShape> shape;  // made for the half extents below
  double shape_hx = 0, shape_hy = 0, shape_hz = 0;
  std::unique_ptr<btCollisionObject> object;
};

// where the ray origin + t * direction (t >= 0) enters the box, in double; 0 if the
// origin is inside it (the ray is blocked at once), infinity if it misses
double ray_box_distance(const Obstacle& obstacle, const Vec3& origin, const Vec3& direction) {
  const Box& b = obstacle.box;
  const double c = obstacle.cos_yaw, s = obstacle.sin_yaw;
  const double px = origin.x - b.cx, py = origin.y - b.cy;
  const double from[3] = {c * px + s * py, -s * px + c * py, origin.z - b.cz};
  const double along[3] = {c * direction.x + s * direction.y, -s * direction.x + c * direction.y,
                           direction.z};
  const double half[3] = {b.hx, b.hy, b.hz};
  double enter = 0, leave = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    if (along[k] == 0) {
      if (std::abs(from[k]) > half[k]) return std::numeric_limits<double>::infinity();
      continue;
    }
    double t0 = (-half[k] - from[k]) / along[k], t1 = (half[k] - from[k]) / along[k];
    if (t0 > t1) std::swap(t0, t1);
    enter = std::max(enter, t0);
    leave = std::min(leave, t1);
    if (enter > leave) return std::numeric_limits<double>::infinity();
  }
  return enter;
}

// the lowest obstacle index among contacts deeper than the tolerance; pairs that
// cannot lower it are skipped before Bullet computes their contacts
struct FirstPenetration : btCollisionWorld::ContactResultCallback {
  const btCollisionObject* body = nullptr;
  double tolerance = 0;
  bool want_index = false;
  int first = -1;

  bool needsCollision(btBroadphaseProxy* proxy) const override {
    if (first >= 0) {
      if (!want_index) return false;
      const auto* other = static_cast<const btCollisionObject*>(proxy->m_clientObject);
      if (other->getUserIndex() >= first) return false;
    }
    return ContactResultCallback::needsCollision(proxy);
  }

  btScalar addSingleResult(btManifoldPoint& point, const btCollisionObjectWrapper* a, int, int,
                           const btCollisionObjectWrapper* b, int, int) override {
    if (static_cast<double>(point.getDistance()) < -tolerance) {
      const btCollisionObject* other =
          a->getCollisionObject() == body ? b->getCollisionObject() : a->getCollisionObject();
      const int i = other->getUserIndex();
      if (first < 0 || i < first) first = i;
    }
    return 0;
  }
};

// the nearest exact hit among the boxes whose bounding boxes the ray crosses
struct NearestHit : btBroadphaseRayCallback {
  const std::vector<Obstacle>* obstacles = nullptr;
  Vec3 origin, direction;
  double nearest = 0;

  bool process(const btBroadphaseProxy* proxy) override {
    const auto* object = static_cast<const btCollisionObject*>(proxy->m_clientObject);
    nearest = std::min(nearest, ray_box_distance((*obstacles)[object->getUserIndex()], origin, direction));
    return true;
  }
};

// a query meets a few dozen boxes at most; Bullet's default pools (4096 manifolds
// and algorithms, some megabytes) were most of the time it took to build a world
btDefaultCollisionConstructionInfo small_pools() {
  btDefaultCollisionConstructionInfo info;
  info.m_defaultMaxPersistentManifoldPoolSize = 64;
  info.m_defaultMaxCollisionAlgorithmPoolSize = 64;
  return info;
}

}  // namespace

struct Physics::Impl {
  // no pairs are ever needed (the world is never stepped), so none are kept
  btNullPairCache pairs;
  btDefaultCollisionConfiguration configuration{small_pools()};
  btCollisionDispatcher dispatcher{&configuration};
  btDbvtBroadphase broadphase{&pairs};
  btCollisionWorld world{&dispatcher, &broadphase, &configuration};
  std::vector<Obstacle> obstacles;

  Impl() {
    // contactTest asks for "closest points", which for two boxes Bullet answers with
    // GJK on boxes rounded by their margin (corners 1.7 cm short); the box-box
    // detector it uses for contacts is exact, so use it here too
    dispatcher.registerClosestPointsCreateFunc(
        BOX_SHAPE_PROXYTYPE, BOX_SHAPE_PROXYTYPE,
        configuration.getCollisionAlgorithmCreateFunc(BOX_SHAPE_PROXYTYPE, BOX_SHAPE_PROXYTYPE));
  }

  ~Impl() {
    // the world must let go of the objects before they are destroyed
    for (Obstacle& obstacle : obstacles) {
      if (obstacle.in_world) world.removeCollisionObject(obstacle.object.get());
    }
  }

  void place(int i, const Box& box) {
    Obstacle& obstacle = obstacles[i];
    obstacle.box = box;
    obstacle.cos_yaw = std::cos(box.yaw);
    obstacle.sin_yaw = std::sin(box.yaw);
    if (!box.collides) {
      update_membership(obstacle);
      return;
    }
    if (!obstacle.shape || obstacle.shape_hx != box.hx || obstacle.shape_hy != box.hy ||
        obstacle.shape_hz != box.hz) {
      auto shape =
          std::make_unique<btBoxShape>(btVector3(btScalar(box.hx), btScalar(box.hy), btScalar(box.hz)));
      if (!obstacle.object) {
        obstacle.object = std::make_unique<btCollisionObject>();
        obstacle.object->setUserIndex(i);
      }
      obstacle.object->setCollisionShape(shape.get());
      obstacle.shape = std::move(shape);
      obstacle.shape_hx = box.hx;
      obstacle.shape_hy = box.hy;
      obstacle.shape_hz = box.hz;
    }
    obstacle.object->setWorldTransform(box_transform(box.cx, box.cy, box.cz, box.yaw));
    if (obstacle.in_world) world.updateSingleAabb(obstacle.object.get());
    update_membership(obstacle);
  }

  void update_membership(Obstacle& obstacle) {
    const bool wanted = obstacle.box.collides && obstacle.enabled;
    if (wanted == obstacle.in_world) return;
    if (wanted) {
      world.addCollisionObject(obstacle.object.get());
    } else {
      world.removeCollisionObject(obstacle.object.get());
    }
    obstacle.in_world = wanted;
  }

  static Impl& checked(const std::unique_ptr<Impl>& impl) {
    if (!impl) throw std::logic_error("Physics: used after it was moved from");
    return *impl;
  }

  void check_index(const char* method, int i) const {
    if (i < 0 || i >= static_cast<int>(obstacles.size())) {
      throw std::out_of_range(std::string("Physics::") + method + ": obstacle index " + std::to_string(i) +
                              " out of range for " + std::to_string(obstacles.size()) + " obstacles");
    }
  }
};

Physics::Physics(const std::vector<Box>& obstacles) : impl_(std::make_unique<Impl>()) {
  if (obstacles.size() > static_cast<size_t>(std::numeric_limits<int>::max())) {
    throw std::invalid_argument("Physics: " + std::to_string(obstacles.size()) +
                                " obstacles, expected at most " +
                                std::to_string(std::numeric_limits<int>::max()));
  }
  for (size_t i = 0; i < obstacles.size(); ++i) {
    if (obstacles[i].collides) check_box(obstacles[i], "Physics: obstacle", i);
  }
  impl_->obstacles.resize(obstacles.size());
  for (size_t i = 0; i < obstacles.size(); ++i) impl_->place(static_cast<int>(i), obstacles[i]);
}

Physics::~Physics() = default;
Physics::Physics(Physics&&) noexcept = default;
Physics& Physics::operator=(Physics&&) noexcept = default;

bool Physics::collides(const std::vector<Box>& parts, const Pose2& pose, double tolerance, int* which) const {
  Impl& impl = Impl::checked(impl_);
  if (which) *which = -1;
  if (!(std::isfinite(pose.x) && std::isfinite(pose.y) && std::isfinite(pose.yaw))) {
    throw std::invalid_argument("Physics::collides: the pose has a coordinate that is not finite");
  }
  if (!(tolerance >= 0 && std::isfinite(tolerance))) {
    throw std::invalid_argument("Physics::collides: expected a tolerance >= 0 m, got " + number(tolerance));
  }
  // the body's parts placed in the world frame (in double), as children of a compound
  // whose own transform is the identity
  const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
  std::vector<btBoxShape> shapes;
  shapes.reserve(parts.size());
  btCompoundShape body(/*enableDynamicAabbTree=*/false, static_cast<int>(parts.size()));
  for (size_t k = 0; k < parts.size(); ++k) {
    const Box& part = parts[k];
    if (!part.collides) continue;
    check_box(part, "Physics::collides: part", k);
    shapes.emplace_back(btVector3(btScalar(part.hx), btScalar(part.hy), btScalar(part.hz)));
    body.addChildShape(box_transform(pose.x + c * part.cx - s * part.cy, pose.y + s * part.cx + c * part.cy,
                                     part.cz, pose.yaw + part.yaw),
                       &shapes.back());
  }
  if (shapes.empty()) return false;

  btCollisionObject object;
  object.setCollisionShape(&body);
  object.setWorldTransform(btTransform::getIdentity());
  FirstPenetration result;
  result.body = &object;
  result.tolerance = tolerance;
  result.want_index = which != nullptr;
  impl.world.contactTest(&object, result);
  if (which) *which = result.first;
  return result.first >= 0;
}

double Physics::ray(const Vec3& origin, const Vec3& direction, double max_range) const {
  Impl& impl = Impl::checked(impl_);
  if (!(std::isfinite(origin.x) && std::isfinite(origin.y) && std::isfinite(origin.z))) {
    throw std::invalid_argument("Physics::ray: the origin has a coordinate that is not finite");
  }
  const double length =
      std::sqrt(direction.x * direction.x + direction.y * direction.y + direction.z * direction.z);
  if (!(length > 0 && std::isfinite(length))) {
    throw std::invalid_argument("Physics::ray: expected a unit direction, got one of length " +
                                number(length));
  }
  if (!(max_range >= 0 && std::isfinite(max_range))) {
    throw std::invalid_argument("Physics::ray: expected a max_range >= 0 m, got " + number(max_range));
  }
  // Bullet's own ray test on boxes converges only to about a centimetre, so Bullet's
  // tree picks the candidates and the distance to each is computed exactly
  NearestHit hit;
  hit.obstacles = &impl.obstacles;
  hit.origin = origin;
  hit.direction = {direction.x / length, direction.y / length, direction.z / length};
  hit.nearest = max_range;
  const btVector3 unit(btScalar(hit.direction.x), btScalar(hit.direction.y), btScalar(hit.direction.z));
  for (int k = 0; k < 3; ++k) {
    hit.m_rayDirectionInverse[k] = unit[k] == 0 ? btScalar(BT_LARGE_FLOAT) : btScalar(1) / unit[k];
    hit.m_signs[k] = hit.m_rayDirectionInverse[k] < 0;
  }
  const btVector3 from(btScalar(origin.x), btScalar(origin.y), btScalar(origin.z));
  const btVector3 to = from + unit * btScalar(max_range);
  hit.m_lambda_max = btScalar(max_range);
  const btVector3 pad(kRayPadM, kRayPadM, kRayPadM);
  impl.broadphase.rayTest(from, to, hit, -pad, pad);
  return hit.nearest;
}

void Physics::move(int i, const Box& box) {
  Impl& impl = Impl::checked(impl_);
  impl.check_index("move", i);
  if (box.collides) check_box(box, "Physics::move: obstacle", static_cast<size_t>(i));
  impl.place(i, box);
}

void Physics::set_enabled(int i, bool enabled) {
  Impl& impl = Impl::checked(impl_);
  impl.check_index("set_enabled", i);
  impl.obstacles[i].enabled = enabled;
  impl.update_membership(impl.obstacles[i]);
}

int Physics::size() const noexcept { return impl_ ? static_cast<int>(impl_->obstacles.size()) : 0; }

}  // namespace mlr::sim
