// Device memory for the OpenMP target offload backend (kernels/launch_offload.hpp).
//
// A DeviceMirror gives std::vectors of the engine a block of device memory
// each (omp_target_alloc), keyed by the vector object, not by its data
// pointer, so a host vector may be resized and its mirror follows at the next
// upload or resize. Kernels get the device addresses (get) and never see the
// host ones; every copy between host and device is an explicit call here, so
// host/engine/device_sync.cpp can name each one and say why it is there.
//
// The host vector stays the owner of the size; the mirror owns only device
// memory and frees it when destroyed. Nothing here needs a compiler with
// offload support (the omp_target_* routines also exist for the host device),
// but only an offload build uses it.
//
// offload_self_check() runs once per process, before the first engine of
// the offload backend: a tiny target region that reports whether it ran off
// the host, and a round trip of a few values through device memory.
#pragma once

#include <cstddef>
#include <string>
#include <unordered_map>
#include <vector>

namespace spheroshear {

class DeviceMirror {
 public:
  explicit DeviceMirror(int device);
  ~DeviceMirror();
  DeviceMirror(const DeviceMirror&) = delete;
  DeviceMirror& operator=(const DeviceMirror&) = delete;

  int device() const { return device_; }

  // Device address of v's mirror; nullptr while v is empty. Throws
  // std::logic_error for a vector never uploaded or resized here: a kernel
  // must not get a host address.
  template <class T>
  T* get(const std::vector<T>& v) const {
    return static_cast<T*>(find(&v, v.size() * sizeof(T)));
  }
  // Makes v's mirror v.size() elements long; its contents are undefined when
  // the size changed (a buffer the next kernel writes before reading).
  template <class T>
  void resize(const std::vector<T>& v) {
    ensure(&v, v.size() * sizeof(T));
  }
  // Host -> device: the mirror becomes a copy of v.
  template <class T>
  void upload(const std::vector<T>& v) {
    copy_in(ensure(&v, v.size() * sizeof(T)), v.data(), v.size() * sizeof(T));
  }
  // Device -> host: v becomes a copy of its mirror (same size).
  template <class T>
  void download(std::vector<T>& v) const {
    copy_out(v.data(), find(&v, v.size() * sizeof(T)), v.size() * sizeof(T));
  }
  // Device -> device: dst's mirror becomes a copy of src's (dst as long as src).
  template <class T>
  void copy(const std::vector<T>& dst, const std::vector<T>& src) {
    copy_dev(ensure(&dst, src.size() * sizeof(T)), find(&src, src.size() * sizeof(T)),
             src.size() * sizeof(T));
  }

  std::size_t bytes() const;  // device memory held

 private:
  struct Block {
    void* ptr = nullptr;
    std::size_t bytes = 0;
  };
  void* ensure(const void* key, std::size_t bytes);
  void* find(const void* key, std::size_t bytes) const;
  void copy_in(void* dev, const void* host, std::size_t bytes);
  void copy_out(void* host, const void* dev, std::size_t bytes) const;
  void copy_dev(void* dst, const void* src, std::size_t bytes);

  int device_;
  int host_;
  std::unordered_map<const void*, Block> blocks_;
};

struct OffloadReport {
  bool built = false;       // this build has the offload backend
  bool mandatory = false;   // OMP_TARGET_OFFLOAD=MANDATORY
  int devices = 0;          // omp_get_num_devices()
  int device = -1;          // the device the engines use (omp_get_default_device())
  bool on_device = false;   // the check region ran off the host (omp_is_initial_device() == 0)
  bool round_trip = false;  // values copied to the device, changed there and back are right
  bool ok = false;          // on_device && round_trip
  std::string message;      // one line for run.json and error messages
};

// The start-up check, run once per process (later calls return the first
// result). Throws InputError (exit code 2) when offloading is mandatory and
// the check failed, or when this build has no offload backend.
const OffloadReport& offload_self_check();

}  // namespace spheroshear
