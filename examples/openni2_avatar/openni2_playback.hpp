// examples/openni2_avatar/openni2_playback.hpp -- a small RAII layer over OpenNI2 for the
// example and its playback test: opens a live device or an .oni recording, reads depth
// frames and summarises them (count, resolution, timing, depth range).
//
// OpenNI2 on Debian (libopenni2-0): the library reads /etc/openni2/OpenNI.ini and loads
// its drivers from <libdir>/OpenNI2/Drivers (libOniFile.so plays .oni files; PS1080
// and PSLink look for USB devices and stay silent when there are none), so playback
// works headless with no environment variables: no display, no USB, no logs written.
// Upstream OpenNI2 builds resolve the same "OpenNI2/Drivers" folder relative to
// libOpenNI2.so and read an OpenNI.ini beside it (Repository= under [Drivers]).
//
// Thread safety: one Session per thread; OpenNI2 itself is initialised once per
// process (OpenNI::initialize is reference counted by the library).
#pragma once

#include <OpenNI.h>

#include <chrono>
#include <cstdint>
#include <limits>
#include <string>
#include <thread>
#include <vector>

namespace openni2_example {

/// One depth frame as read from the stream.
struct DepthFrameInfo {
  int frame_index = -1;             ///< VideoFrameRef::getFrameIndex() (1-based in recordings)
  int width = 0, height = 0;
  std::uint64_t timestamp_us = 0;   ///< VideoFrameRef::getTimestamp(), microseconds
  int valid_pixels = 0;             ///< non-zero depth
  int min_mm = 0, max_mm = 0;       ///< over valid pixels
  double mean_mm = 0.0;
};

/// Summary of a run of frames.
struct PlaybackSummary {
  int frames = 0;
  int width = 0, height = 0;        ///< of the first frame
  bool same_resolution = true;
  double mean_interval_ms = 0.0;    ///< between consecutive timestamps
  double max_interval_ms = 0.0;
  double fps = 0.0;
  bool timestamps_increasing = true;
  int min_mm = 0, max_mm = 0;       ///< over all frames
};

inline PlaybackSummary summarise(const std::vector<DepthFrameInfo>& frames) {
  PlaybackSummary s;
  s.frames = static_cast<int>(frames.size());
  if (frames.empty()) return s;
  s.width = frames.front().width;
  s.height = frames.front().height;
  s.min_mm = std::numeric_limits<int>::max();
  double sum = 0.0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const DepthFrameInfo& f = frames[i];
    s.same_resolution = s.same_resolution && f.width == s.width && f.height == s.height;
    if (f.valid_pixels > 0) {
      s.min_mm = f.min_mm < s.min_mm ? f.min_mm : s.min_mm;
      s.max_mm = f.max_mm > s.max_mm ? f.max_mm : s.max_mm;
    }
    if (i == 0) continue;
    const double d = (static_cast<double>(f.timestamp_us) - static_cast<double>(frames[i - 1].timestamp_us)) * 1e-3;
    s.timestamps_increasing = s.timestamps_increasing && d > 0.0;
    s.max_interval_ms = d > s.max_interval_ms ? d : s.max_interval_ms;
    sum += d;
  }
  if (s.min_mm == std::numeric_limits<int>::max()) s.min_mm = 0;
  if (frames.size() > 1) {
    s.mean_interval_ms = sum / static_cast<double>(frames.size() - 1);
    s.fps = s.mean_interval_ms > 0.0 ? 1000.0 / s.mean_interval_ms : 0.0;
  }
  return s;
}

/// Depth statistics of one frame (PIXEL_FORMAT_DEPTH_1_MM or _100_UM); with `depth_mm`
/// the frame's depth in millimetres too (row-major, 0 = no depth).
inline DepthFrameInfo describe(const openni::VideoFrameRef& frame, std::vector<std::uint16_t>* depth_mm = nullptr) {
  DepthFrameInfo info;
  info.frame_index = frame.getFrameIndex();
  info.width = frame.getWidth();
  info.height = frame.getHeight();
  info.timestamp_us = frame.getTimestamp();
  const bool tenth_mm = frame.getVideoMode().getPixelFormat() == openni::PIXEL_FORMAT_DEPTH_100_UM;
  const auto* row = static_cast<const unsigned char*>(frame.getData());
  const int stride = frame.getStrideInBytes();
  double sum = 0.0;
  int lo = std::numeric_limits<int>::max(), hi = 0;
  if (depth_mm) depth_mm->assign(static_cast<std::size_t>(info.width) * static_cast<std::size_t>(info.height), 0);
  for (int y = 0; row && y < info.height; ++y, row += stride) {
    const auto* px = reinterpret_cast<const openni::DepthPixel*>(row);
    for (int x = 0; x < info.width; ++x) {
      const int d = tenth_mm ? px[x] / 10 : px[x];
      if (depth_mm) (*depth_mm)[static_cast<std::size_t>(y) * static_cast<std::size_t>(info.width) + static_cast<std::size_t>(x)] = static_cast<std::uint16_t>(d);
      if (d <= 0) continue;
      ++info.valid_pixels;
      sum += d;
      lo = d < lo ? d : lo;
      hi = d > hi ? d : hi;
    }
  }
  if (info.valid_pixels > 0) {
    info.min_mm = lo;
    info.max_mm = hi;
    info.mean_mm = sum / info.valid_pixels;
  }
  return info;
}

/// OpenNI2 + one device (live or a recording) + optionally its depth stream.
class Session {
 public:
  Session() = default;
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;
  ~Session() { close(); }

  /// `uri`: path of an .oni file, or empty for the first live device. With
  /// `realtime` false a recording plays in OpenNI's manual mode (every frame
  /// delivered, as fast as it is read); with true at the recorded speed.
  bool open(const std::string& uri, bool realtime, std::string& error) {
    close();
    if (openni::OpenNI::initialize() != openni::STATUS_OK) {
      error = std::string("OpenNI::initialize failed: ") + openni::OpenNI::getExtendedError();
      return false;
    }
    initialized_ = true;
    if (device_.open(uri.empty() ? openni::ANY_DEVICE : uri.c_str()) != openni::STATUS_OK) {
      error = "could not open " + (uri.empty() ? std::string("a live OpenNI2 device") : "'" + uri + "'") + ": " +
              openni::OpenNI::getExtendedError();
      return false;
    }
    if (device_.isFile()) {
      openni::PlaybackControl* playback = device_.getPlaybackControl();
      if (playback) {
        playback->setRepeatEnabled(false);
        playback->setSpeed(realtime ? 1.0f : -1.0f);
      }
    }
    return true;
  }

  /// Creates and starts the depth stream (not needed when NiTE2 reads the device).
  bool start_depth(std::string& error) {
    if (depth_.create(device_, openni::SENSOR_DEPTH) != openni::STATUS_OK) {
      error = std::string("the device has no depth stream: ") + openni::OpenNI::getExtendedError();
      return false;
    }
    if (depth_.start() != openni::STATUS_OK) {
      error = std::string("could not start the depth stream: ") + openni::OpenNI::getExtendedError();
      return false;
    }
    depth_started_ = true;
    return true;
  }

  bool is_file() const { return device_.isValid() && device_.isFile(); }

  /// Frames in the recording's depth stream; -1 for a live device or before start_depth().
  int recorded_frames() {
    if (!is_file() || !depth_started_) return -1;
    openni::PlaybackControl* playback = device_.getPlaybackControl();
    return playback ? playback->getNumberOfFrames(depth_) : -1;
  }

  /// Next depth frame (and its depth image when `depth_mm` is given). false on timeout
  /// or error (error says which).
  bool read(DepthFrameInfo& info, int timeout_ms, std::string& error, std::vector<std::uint16_t>* depth_mm = nullptr) {
    openni::VideoStream* streams[] = {&depth_};
    int ready = -1;
    const openni::Status st = openni::OpenNI::waitForAnyStream(streams, 1, &ready, timeout_ms);
    if (st != openni::STATUS_OK) {
      error = st == openni::STATUS_TIME_OUT ? "no frame within " + std::to_string(timeout_ms) + " ms"
                                           : std::string("waitForAnyStream: ") + openni::OpenNI::getExtendedError();
      return false;
    }
    openni::VideoFrameRef frame;
    if (depth_.readFrame(&frame) != openni::STATUS_OK || !frame.isValid()) {
      error = std::string("readFrame: ") + openni::OpenNI::getExtendedError();
      return false;
    }
    info = describe(frame, depth_mm);
    return true;
  }

  /// Reads a whole recording (at most `max_frames` when >= 0). With `keep`, the depth
  /// image of frame number `keep_index` (0-based, clamped to the last frame read) is
  /// stored there.
  bool read_all(std::vector<DepthFrameInfo>& frames, int max_frames, std::string& error,
                std::vector<std::uint16_t>* keep = nullptr, int keep_index = 0) {
    const int total = recorded_frames();
    const int limit = total >= 0 && (max_frames < 0 || max_frames > total) ? total : max_frames;
    DepthFrameInfo info;
    std::vector<std::uint16_t> image;
    while (limit < 0 || static_cast<int>(frames.size()) < limit) {
      const bool want = keep && static_cast<int>(frames.size()) <= keep_index;
      if (!read(info, 2000, error, want ? &image : nullptr)) return limit < 0 && !frames.empty();  // a live stream ends on timeout
      if (want) *keep = image;
      frames.push_back(info);
    }
    return true;
  }

  openni::Device& device() { return device_; }

  void close() {
    if (depth_started_) {
      depth_.stop();
      // libOniFile (OpenNI 2.2, PlayerDevice) races here: its playback thread walks the
      // device's stream list without a lock on every pass of its main loop, and
      // destroyStream unlinks and frees the stream without one, so a destroy that lands
      // mid-walk crashes the playback thread (the example on the sample recording, both
      // cores loaded: 13 of 300 runs; at the end of a recording without repeat the thread
      // spins on that walk). Once no stream is started the thread sleeps 10 ms between
      // walks; waiting a few of its passes first makes the destroy land while it sleeps
      // (0 of 600 runs). Live devices have no playback thread.
      if (device_.isFile()) std::this_thread::sleep_for(std::chrono::milliseconds(30));
    }
    depth_started_ = false;
    if (depth_.isValid()) depth_.destroy();
    if (device_.isValid()) device_.close();
    if (initialized_) openni::OpenNI::shutdown();
    initialized_ = false;
  }

 private:
  bool initialized_ = false;
  bool depth_started_ = false;
  openni::Device device_;
  openni::VideoStream depth_;
};

}  // namespace openni2_example
