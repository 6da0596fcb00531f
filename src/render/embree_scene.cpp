#include "render/embree_scene.hpp"

#include <embree3/rtcore.h>

#include <cstring>
#include <mutex>
#include <string>

#include "plateau/error.hpp"

namespace plateau::render_detail {

namespace {

std::string device_error_text(RTCDevice device) {
  switch (rtcGetDeviceError(device)) {
    case RTC_ERROR_NONE:
      return "no error";
    case RTC_ERROR_INVALID_ARGUMENT:
      return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION:
      return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY:
      return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU:
      return "unsupported CPU";
    case RTC_ERROR_CANCELLED:
      return "cancelled";
    default:
      return "unknown error";
  }
}

// One device for the whole process: creating a device is costly and a device serves any number
// of scenes from any thread.
RTCDevice shared_device() {
  static std::once_flag once;
  static RTCDevice device = nullptr;
  std::call_once(once, [] { device = rtcNewDevice(nullptr); });
  if (device == nullptr) throw IoError("ray tracing: cannot create the Embree device");
  return device;
}

}  // namespace

struct RayScene::Impl {
  RTCScene scene = nullptr;
};

RayScene::RayScene(const std::vector<Eigen::Vector3f>& vertices, const std::vector<Tri>& triangles)
    : impl_(std::make_unique<Impl>()) {
  RTCDevice device = shared_device();
  impl_->scene = rtcNewScene(device);
  if (impl_->scene == nullptr) {
    throw IoError("ray tracing: cannot create a scene: " + device_error_text(device));
  }
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);
  if (!triangles.empty()) {
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), vertices.size()));
    auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
        geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), triangles.size()));
    if (vb == nullptr || ib == nullptr) {
      rtcReleaseGeometry(geom);
      rtcReleaseScene(impl_->scene);
      throw IoError("ray tracing: cannot allocate buffers: " + device_error_text(device));
    }
    for (std::size_t i = 0; i < vertices.size(); ++i) {
      std::memcpy(vb + 3 * i, vertices[i].data(), 3 * sizeof(float));
    }
    for (std::size_t i = 0; i < triangles.size(); ++i) {
      for (int k = 0; k < 3; ++k) ib[3 * i + k] = static_cast<unsigned>(triangles[i][k]);
    }
    rtcCommitGeometry(geom);
    rtcAttachGeometry(impl_->scene, geom);
    rtcReleaseGeometry(geom);
  }
  rtcCommitScene(impl_->scene);
}

RayScene::~RayScene() {
  if (impl_ && impl_->scene != nullptr) rtcReleaseScene(impl_->scene);
}

bool RayScene::intersect(const Eigen::Vector3f& org, const Eigen::Vector3f& dir, float t_near,
                         float t_far, RayHit* hit) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  rh.ray.org_x = org.x();
  rh.ray.org_y = org.y();
  rh.ray.org_z = org.z();
  rh.ray.dir_x = dir.x();
  rh.ray.dir_y = dir.y();
  rh.ray.dir_z = dir.z();
  rh.ray.tnear = t_near;
  rh.ray.tfar = t_far;
  rh.ray.time = 0.0f;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  hit->t = rh.ray.tfar;
  hit->triangle = rh.hit.primID;
  hit->u = rh.hit.u;
  hit->v = rh.hit.v;
  hit->normal = {rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z};
  return true;
}

}  // namespace plateau::render_detail
