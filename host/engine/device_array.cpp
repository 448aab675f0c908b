// DeviceMirror and the offload start-up check (host/engine/device_array.hpp).
#include "host/engine/device_array.hpp"

#include <omp.h>

#include <cctype>
#include <cstdlib>
#include <stdexcept>

#include "host/base/errors.hpp"

namespace spheroshear {

namespace {

// The device memory routines. LLVM's libomp (clang builds without the
// offload backend, e.g. the sanitizer presets) has no omp_target_*: they live
// in libomptarget. Without the backend no engine makes a DeviceMirror, so
// there they only say so.
#if defined(SPHEROSHEAR_OFFLOAD)
void* target_alloc(std::size_t bytes, int device) { return omp_target_alloc(bytes, device); }
void target_free(void* p, int device) { omp_target_free(p, device); }
int target_memcpy(void* dst, const void* src, std::size_t bytes, int dst_device, int src_device) {
  return omp_target_memcpy(dst, src, bytes, 0, 0, dst_device, src_device);
}
#else
[[noreturn]] void no_backend() {
  throw std::logic_error("offload: this build has no offload backend (configure with -DSPHEROSHEAR_ENABLE_OFFLOAD=ON)");
}
void* target_alloc(std::size_t, int) { no_backend(); }
void target_free(void*, int) {}
int target_memcpy(void*, const void*, std::size_t, int, int) { no_backend(); }
#endif

}  // namespace

DeviceMirror::DeviceMirror(int device) : device_(device), host_(omp_get_initial_device()) {}

DeviceMirror::~DeviceMirror() {
  for (auto& kv : blocks_)
    if (kv.second.ptr) target_free(kv.second.ptr, device_);
}

void* DeviceMirror::ensure(const void* key, std::size_t bytes) {
  Block& b = blocks_[key];
  if (b.bytes != bytes) {
    if (b.ptr) target_free(b.ptr, device_);
    b.ptr = nullptr;
    b.bytes = 0;
    if (bytes > 0) {
      b.ptr = target_alloc(bytes, device_);
      if (!b.ptr)
        throw std::runtime_error("offload: omp_target_alloc of " + std::to_string(bytes) +
                                 " bytes failed on device " + std::to_string(device_));
    }
    b.bytes = bytes;
  }
  return b.ptr;
}

void* DeviceMirror::find(const void* key, std::size_t bytes) const {
  if (bytes == 0) return nullptr;
  const auto it = blocks_.find(key);
  if (it == blocks_.end() || it->second.bytes != bytes)
    throw std::logic_error("offload: a host array reached a kernel without its device copy "
                           "(missing upload or resize in host/engine/device_sync.cpp)");
  return it->second.ptr;
}

void DeviceMirror::copy_in(void* dev, const void* host, std::size_t bytes) {
  if (bytes && target_memcpy(dev, host, bytes, device_, host_) != 0)
    throw std::runtime_error("offload: host to device copy failed");
}

void DeviceMirror::copy_out(void* host, const void* dev, std::size_t bytes) const {
  if (bytes && target_memcpy(host, dev, bytes, host_, device_) != 0)
    throw std::runtime_error("offload: device to host copy failed");
}

void DeviceMirror::copy_dev(void* dst, const void* src, std::size_t bytes) {
  if (bytes && target_memcpy(dst, src, bytes, device_, device_) != 0)
    throw std::runtime_error("offload: device to device copy failed");
}

std::size_t DeviceMirror::bytes() const {
  std::size_t s = 0;
  for (const auto& kv : blocks_) s += kv.second.bytes;
  return s;
}

namespace {

bool offload_mandatory() {
  const char* env = std::getenv("OMP_TARGET_OFFLOAD");
  if (!env) return false;
  std::string v(env);
  for (char& c : v) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return v == "MANDATORY";
}

OffloadReport run_self_check() {
  OffloadReport r;
  r.mandatory = offload_mandatory();
#if defined(SPHEROSHEAR_OFFLOAD)
  r.built = true;
  r.devices = omp_get_num_devices();
  // No device: target regions and omp_target_* fall back to the host. Asking
  // for one under MANDATORY would abort inside the runtime (libomptarget) or,
  // with libgomp 12, silently run on the host; say it plainly instead.
  if (r.devices == 0) {
    r.device = omp_get_initial_device();
    r.message = "no offload device (omp_get_num_devices() = 0): target regions run on the host";
  } else {
    r.device = omp_get_default_device();
    int initial = 1;
    const int dev = r.device;
#pragma omp target device(dev) map(from : initial)
    { initial = omp_is_initial_device(); }
    r.on_device = initial == 0;
    // Round trip: host -> device, changed by a kernel on the device, back.
    constexpr int kN = 64;
    double host[kN];
    for (int i = 0; i < kN; ++i) host[i] = 0.5 * i;
    DeviceMirror m(dev);
    std::vector<double> v(host, host + kN);
    m.upload(v);
    double* p = m.get(v);
#pragma omp target teams distribute parallel for device(dev) is_device_ptr(p)
    for (int i = 0; i < kN; ++i) p[i] = 3 * p[i] + 1;
    v.assign(kN, -1.0);  // the host copy must not pass for the device's
    m.download(v);
    r.round_trip = true;
    for (int i = 0; i < kN; ++i) r.round_trip = r.round_trip && v[i] == 3 * host[i] + 1;
    r.message = std::string(r.on_device ? "target region ran on device " : "target region ran on the host, device ") +
                std::to_string(dev) + " of " + std::to_string(r.devices) +
                (r.round_trip ? ", round trip ok" : ", round trip wrong");
  }
  r.ok = r.on_device && r.round_trip;
#else
  r.message = "this build has no offload backend (configure with -DSPHEROSHEAR_ENABLE_OFFLOAD=ON)";
#endif
  return r;
}

}  // namespace

const OffloadReport& offload_self_check() {
  static const OffloadReport report = run_self_check();
  if (!report.built) throw InputError("backend offload: " + report.message);
  if (report.mandatory && !report.ok)
    throw InputError("backend offload with OMP_TARGET_OFFLOAD=MANDATORY: offload self-check failed: " +
                     report.message);
  return report;
}

}  // namespace spheroshear
