// talkinghead.hpp: header-only C++11 RAII wrapper over talkinghead.h.
//
// th::Head owns a th_head (freed in its destructor, movable, not copyable); every call that
// fails throws th::Error with the status and the thread's last error message.
//
//   th::Head head;                       // the built-in head
//   head.push_phoneme("a", 0.0, 0.12);
//   std::vector<float> y = head.params(0.05);
#ifndef TALKINGHEAD_HPP
#define TALKINGHEAD_HPP

#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "talkinghead.h"

namespace th {

/// A failed call: the status and the message of th_last_error_message.
class Error : public std::runtime_error {
 public:
  Error(th_status status, const std::string &message)
      : std::runtime_error(std::string(th_status_str(status)) + ": " + message), status_(status) {}
  /// The status the call returned.
  th_status status() const { return status_; }

 private:
  th_status status_;
};

/// The calling thread's last error message.
inline std::string last_error() {
  size_t need = 0;
  if (th_last_error_message(nullptr, 0, &need) != TH_STATUS_OK) return std::string();
  std::string s(need, '\0');
  if (need == 0 || th_last_error_message(&s[0], s.size(), nullptr) != TH_STATUS_OK) return std::string();
  s.resize(need - 1);
  return s;
}

/// Throws th::Error unless `s` is TH_STATUS_OK.
inline void check(th_status s) {
  if (s != TH_STATUS_OK) throw Error(s, last_error());
}

/// A talking head (see th_head in talkinghead.h). One thread at a time per head.
class Head {
 public:
  /// The built-in head with the built-in mapping.
  Head() { check(th_head_new(TH_ABI_VERSION, nullptr, &h_)); }
  /// A head from a model file (.glb); an empty mapping path keeps the built-in mapping.
  explicit Head(const std::string &model_path, const std::string &mapping_path = std::string()) {
    th_head_options o = th_head_options_default();
    if (!model_path.empty()) {
      o.model_path = model_path.data();
      o.model_path_len = model_path.size();
    }
    if (!mapping_path.empty()) {
      o.mapping_path = mapping_path.data();
      o.mapping_path_len = mapping_path.size();
    }
    check(th_head_new(TH_ABI_VERSION, &o, &h_));
  }
  ~Head() { th_head_free(h_); }
  Head(const Head &) = delete;
  Head &operator=(const Head &) = delete;
  Head(Head &&other) noexcept : h_(other.h_) { other.h_ = nullptr; }
  Head &operator=(Head &&other) noexcept {
    std::swap(h_, other.h_);
    return *this;
  }

  /// The C handle (still owned by this object).
  th_head *get() const { return h_; }

  void load_mapping(const std::string &path) { check(th_head_load_mapping(h_, path.data(), path.size())); }
  void load_track(const std::string &path) { check(th_head_load_track(h_, path.data(), path.size())); }
  void load_phonemes(const std::string &path) { check(th_head_load_phonemes(h_, path.data(), path.size())); }
  /// Timing data held in memory: `format` "azure", "oculus", "words" (phonemised by eSpeak NG
  /// in `voice`, "en" when empty) or a label format (docs/tts-timing.md).
  void load_timing(const std::string &data, const std::string &format, const std::string &voice = "") {
    check(th_head_load_timing(h_, data.data(), data.size(), format.data(), format.size(),
                              voice.empty() ? nullptr : voice.data(), voice.size()));
  }
  void set_source(uint32_t source) { check(th_head_set_source(h_, source)); }
  void push_phoneme(const std::string &ipa, double onset, double duration) {
    check(th_head_push_phoneme(h_, ipa.data(), ipa.size(), onset, duration));
  }
  void push_event(const std::string &ipa, double onset) {
    check(th_head_push_event(h_, ipa.data(), ipa.size(), onset));
  }
  void finish(double end) { check(th_head_finish(h_, end)); }
  void clear() { check(th_head_clear(h_)); }
  void advance(double t) { check(th_head_advance(h_, t)); }
  /// The latest time no later push can change, seconds.
  double horizon() const {
    double h = 0;
    check(th_head_horizon(h_, &h, nullptr));
    return h;
  }

  size_t parameter_count() const {
    size_t n = 0;
    check(th_head_parameter_count(h_, &n));
    return n;
  }
  std::vector<std::string> parameter_names() const {
    std::vector<std::string> names;
    for (size_t i = 0, n = parameter_count(); i < n; i++) {
      size_t need = 0;
      check(th_head_parameter_info(h_, i, nullptr, 0, &need, nullptr, nullptr));
      std::string s(need, '\0');
      check(th_head_parameter_info(h_, i, &s[0], s.size(), nullptr, nullptr, nullptr));
      s.resize(need - 1);
      names.push_back(s);
    }
    return names;
  }
  /// The parameters at t seconds.
  std::vector<float> params(double t) const {
    std::vector<float> y(parameter_count());
    check(th_head_eval_params(h_, t, y.data(), y.size()));
    return y;
  }
  /// The articulatory measures at t seconds, millimetres (names: th_measure_name).
  std::vector<float> measures(double t) const {
    std::vector<float> m(th_measure_count());
    check(th_head_eval_measures(h_, t, m.data(), m.size()));
    return m;
  }

  void attach_renderer(const th_render_options &o) { check(th_head_attach_renderer(h_, &o)); }
  /// Renders at t seconds into a tightly packed RGBA buffer (resized to fit).
  void render(double t, std::vector<unsigned char> &rgba) {
    uint32_t w = 0, h = 0;
    check(th_head_render_size(h_, &w, &h));
    rgba.resize(size_t(w) * h * 4);
    check(th_head_render(h_, t, rgba.data(), rgba.size(), size_t(w) * 4));
  }

 private:
  th_head *h_ = nullptr;
};

}  // namespace th

#endif  // TALKINGHEAD_HPP
