/* Every exported function of libtalkinghead with good and bad arguments.
 * Usage: abi_test MODEL.glb MAPPING.json TRACK.tsv LABELS.pho STEREO.wav OUT_DIR [render]
 * (STEREO.wav: 16 kHz, 2 channels, 1600 frames, left 0.5, right -0.25, 32-bit float)
 * Exits 0 when every check passes; prints the first failure otherwise. */
#define _POSIX_C_SOURCE 200112L /* sockets, for the weight sender's receiver */
#include <arpa/inet.h>
#include <math.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"

struct log_count {
  int messages;
  int warnings;
};

static void on_log(void *user_data, uint32_t level, const char *message, size_t len) {
  struct log_count *c = (struct log_count *)user_data;
  c->messages++;
  if (level == TH_LOG_WARN) c->warnings++;
  (void)message;
  (void)len;
}

/* The last error is non-empty and mentions `word`. */
static int last_error_has(const char *word) {
  char m[1024];
  if (th_last_error_message(m, sizeof m, NULL) != TH_STATUS_OK) return 0;
  return strstr(m, word) != NULL;
}

static void versions(void) {
  char expect[64];
  snprintf(expect, sizeof expect, "%d.%d.%d", TH_VERSION_MAJOR, TH_VERSION_MINOR, TH_VERSION_PATCH);
  CHECK(strcmp(th_version(), expect) == 0);
  CHECK(th_abi_version() == TH_ABI_VERSION);
  CHECK(strcmp(th_status_str(TH_STATUS_OK), "TH_STATUS_OK") == 0);
  CHECK(strcmp(th_status_str(TH_STATUS_BUFFER_TOO_SMALL), "TH_STATUS_BUFFER_TOO_SMALL") == 0);
  CHECK(strcmp(th_status_str(TH_STATUS_RENDER), "TH_STATUS_RENDER") == 0);
  CHECK(strcmp(th_status_str(12345), "TH_STATUS_UNKNOWN") == 0);
}

static void last_error(void) {
  th_head *h = NULL;
  size_t need = 0;
  char small[4];
  char big[512];
  EXPECT(th_head_new(TH_ABI_VERSION + 1, NULL, &h), TH_STATUS_ABI_MISMATCH);
  CHECK(h == NULL);
  /* Size query, short buffer (untouched), NULL buffer with a capacity, then the message. */
  OK(th_last_error_message(NULL, 0, &need)); /* the one rule: NULL with 0 asks the size */
  CHECK(need > 10);
  memset(small, 'x', sizeof small);
  EXPECT(th_last_error_message(small, sizeof small, NULL), TH_STATUS_BUFFER_TOO_SMALL);
  CHECK(small[0] == 'x' && small[3] == 'x');
  EXPECT(th_last_error_message(NULL, 100, NULL), TH_STATUS_NULL_ARGUMENT);
  OK(th_last_error_message(big, sizeof big, &need));
  CHECK(strlen(big) + 1 == need);
  CHECK(strstr(big, "ABI version") != NULL);
}

static void options_and_creation(const char *model, const char *mapping) {
  th_head *h = NULL;
  th_head_options o = TH_HEAD_OPTIONS_INIT;
  th_head_options d = th_head_options_default();
  CHECK(o.struct_size == d.struct_size && d.model_path == NULL);
  EXPECT(th_head_new(TH_ABI_VERSION, NULL, NULL), TH_STATUS_NULL_ARGUMENT);
  o.struct_size = 4;
  EXPECT(th_head_new(TH_ABI_VERSION, &o, &h), TH_STATUS_STRUCT_SIZE);
  o.struct_size = sizeof o + 8;
  EXPECT(th_head_new(TH_ABI_VERSION, &o, &h), TH_STATUS_STRUCT_SIZE);
  CHECK(h == NULL);
  o.struct_size = sizeof o;
  o.model_path = "";
  o.model_path_len = 0;
  EXPECT(th_head_new(TH_ABI_VERSION, &o, &h), TH_STATUS_INVALID_ARGUMENT);
  o.model_path = NULL;
  o.model_path_len = 3;
  EXPECT(th_head_new(TH_ABI_VERSION, &o, &h), TH_STATUS_NULL_ARGUMENT);
  o.model_path = "\xff\xfe.glb";
  o.model_path_len = 6;
  EXPECT(th_head_new(TH_ABI_VERSION, &o, &h), TH_STATUS_INVALID_UTF8);
  o.model_path = "/nonexistent/head.glb";
  o.model_path_len = strlen(o.model_path);
  EXPECT(th_head_new(TH_ABI_VERSION, &o, &h), TH_STATUS_IO);
  CHECK(last_error_has("/nonexistent/head.glb"));
  o.model_path = mapping; /* a JSON file is not a model */
  o.model_path_len = strlen(mapping);
  CHECK(th_head_new(TH_ABI_VERSION, &o, &h) == TH_STATUS_PARSE);
  CHECK(h == NULL);
  o.model_path = model;
  o.model_path_len = strlen(model);
  o.mapping_path = mapping;
  o.mapping_path_len = strlen(mapping);
  OK(th_head_new(TH_ABI_VERSION, &o, &h));
  CHECK(h != NULL);
  th_head_free(h);
  th_head_free(NULL);
}

static void mapping_track_source(th_head *h, const char *mapping, const char *track, const char *labels) {
  float y[64];
  size_t n = 0;
  double hz = 0, la = 0;
  OK(th_head_parameter_count(h, &n));
  EXPECT(th_head_load_mapping(NULL, S(mapping)), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_load_mapping(h, NULL, 4), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_load_mapping(h, mapping, 0), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_load_mapping(h, S("/nonexistent.json")), TH_STATUS_IO);
  EXPECT(th_head_load_mapping(h, S(track)), TH_STATUS_PARSE);
  OK(th_head_load_mapping(h, S(mapping)));

  EXPECT(th_head_set_source(h, TH_SOURCE_TRACK), TH_STATUS_INVALID_ARGUMENT); /* no track yet */
  EXPECT(th_head_set_source(h, 7), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_set_source(NULL, TH_SOURCE_PHONEMES), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_load_track(h, S(mapping)), TH_STATUS_PARSE);
  EXPECT(th_head_load_track(h, "\xc3\x28", 2), TH_STATUS_INVALID_UTF8);
  EXPECT(th_head_load_track(NULL, S(track)), TH_STATUS_NULL_ARGUMENT);
  OK(th_head_load_track(h, S(track)));
  OK(th_head_set_source(h, TH_SOURCE_TRACK));
  OK(th_head_horizon(h, &hz, NULL));
  CHECK(isinf(hz) && hz > 0);
  OK(th_head_eval_params(h, 0.5, y, n));
  CHECK(y[0] > 0.0f); /* the test track opens the jaw (parameter 0) */
  OK(th_head_set_source(h, TH_SOURCE_PHONEMES));

  EXPECT(th_head_load_phonemes(h, S("/nonexistent.pho")), TH_STATUS_IO);
  EXPECT(th_head_load_phonemes(h, S(mapping)), TH_STATUS_PARSE); /* .json of the wrong kind */
  EXPECT(th_head_load_phonemes(NULL, S(labels)), TH_STATUS_NULL_ARGUMENT);
  OK(th_head_load_phonemes(h, S(labels)));
  OK(th_head_horizon(h, &hz, &la));
  CHECK(isinf(hz) && la > 0.0);
}

static void phonemes(th_head *h, struct log_count *log) {
  double hz = 0, la = 0;
  int warnings;
  OK(th_head_clear(h));
  EXPECT(th_head_clear(NULL), TH_STATUS_NULL_ARGUMENT);
  OK(th_head_horizon(h, &hz, &la));
  CHECK(isinf(hz) && hz < 0);
  EXPECT(th_head_horizon(h, NULL, &la), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_horizon(NULL, &hz, &la), TH_STATUS_NULL_ARGUMENT);

  OK(th_head_push_phoneme(h, S("a"), 0.0, 0.15));
  EXPECT(th_head_push_phoneme(NULL, S("a"), 0.2, 0.1), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_push_phoneme(h, NULL, 1, 0.2, 0.1), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_push_phoneme(h, "a", 0, 0.2, 0.1), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_push_phoneme(h, "\xff", 1, 0.2, 0.1), TH_STATUS_INVALID_UTF8);
  EXPECT(th_head_push_phoneme(h, S("a"), NAN, 0.1), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_push_phoneme(h, S("a"), 0.2, INFINITY), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_push_phoneme(h, S("a"), 0.2, -0.1), TH_STATUS_INVALID_ARGUMENT);
  OK(th_head_push_phoneme(h, S("p"), 0.15, 0.1));
  EXPECT(th_head_push_phoneme(h, S("a"), 0.05, 0.1), TH_STATUS_INVALID_ARGUMENT); /* out of order */
  CHECK(last_error_has("before"));
  OK(th_head_horizon(h, &hz, &la));
  CHECK(isfinite(hz) && fabs(hz - (0.15 - la)) < 1e-9);

  warnings = log->warnings;
  OK(th_head_push_event(h, S("\xca\x98"), 0.25)); /* a click: not in the mapping */
  CHECK(log->warnings == warnings + 1);
  EXPECT(th_head_push_event(h, S("a"), NAN), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_push_event(h, NULL, 0, 0.3), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_push_event(NULL, S("a"), 0.3), TH_STATUS_NULL_ARGUMENT);
  OK(th_head_push_event(h, S("a"), 0.3));
  /* A successful call clears the last error of the failures above. */
  {
    char msg[8];
    size_t need = 0;
    OK(th_last_error_message(msg, sizeof msg, &need));
    CHECK(need == 1 && msg[0] == 0);
  }
  /* The horizon follows the newest onset, as documented. */
  OK(th_head_horizon(h, &hz, &la));
  CHECK(fabs(hz - (0.3 - la)) < 1e-9);
  EXPECT(th_head_finish(h, NAN), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_finish(NULL, 0.5), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_finish(h, 0.2), TH_STATUS_INVALID_ARGUMENT); /* before the newest onset */
  CHECK(last_error_has("before the newest onset"));
  OK(th_head_finish(h, 0.5));
  EXPECT(th_head_finish(h, 0.6), TH_STATUS_INVALID_ARGUMENT); /* twice */
  CHECK(last_error_has("already finished"));
  EXPECT(th_head_push_phoneme(h, S("a"), 0.6, 0.1), TH_STATUS_INVALID_ARGUMENT); /* finished */
  OK(th_head_advance(h, 0.1));
  EXPECT(th_head_advance(h, NAN), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_advance(NULL, 0.1), TH_STATUS_NULL_ARGUMENT);
}

static void parameters_and_measures(th_head *h) {
  size_t n = 0, need = 0, i;
  float y[64], before[64], m[16], lo = 0, hi = 0;
  char name[64], tiny[2];
  memset(y, 0, sizeof y);
  OK(th_head_parameter_count(h, &n));
  CHECK(n >= 12 && n <= 64);
  EXPECT(th_head_parameter_count(h, NULL), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_parameter_count(NULL, &n), TH_STATUS_NULL_ARGUMENT);
  OK(th_head_parameter_info(h, 0, name, sizeof name, &need, &lo, &hi));
  CHECK(strcmp(name, "jaw_open") == 0 && need == 9 && lo == 0.0f && hi == 1.0f);
  OK(th_head_parameter_info(h, n - 1, name, sizeof name, NULL, NULL, NULL));
  EXPECT(th_head_parameter_info(h, n, name, sizeof name, NULL, NULL, NULL), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_parameter_info(h, 0, tiny, sizeof tiny, &need, NULL, NULL), TH_STATUS_BUFFER_TOO_SMALL);
  CHECK(need == 9);
  EXPECT(th_head_parameter_info(h, 0, NULL, 64, NULL, NULL, NULL), TH_STATUS_NULL_ARGUMENT);
  need = 0; /* a size query, by the rule th_head_mesh_info follows too */
  OK(th_head_parameter_info(h, 0, NULL, 0, &need, &lo, &hi));
  CHECK(need == 9 && lo == 0.0f && hi == 1.0f);
  EXPECT(th_head_parameter_info(NULL, 0, name, sizeof name, NULL, NULL, NULL), TH_STATUS_NULL_ARGUMENT);
  for (i = 0; i < n; i++) {
    OK(th_head_parameter_info(h, i, name, sizeof name, NULL, NULL, NULL));
    CHECK(strlen(name) > 0);
  }

  OK(th_head_clear(h));
  OK(th_head_push_phoneme(h, S("a"), 0.0, 0.15));
  OK(th_head_push_phoneme(h, S("p"), 0.15, 0.1));
  OK(th_head_push_phoneme(h, S("a"), 0.25, 0.15));
  OK(th_head_finish(h, 0.4));
  OK(th_head_eval_params(h, 0.07, y, 64));
  CHECK(y[0] > 0.1f); /* the jaw opens for [a] */
  memcpy(before, y, sizeof y);
  EXPECT(th_head_eval_params(h, 0.2, y, n - 1), TH_STATUS_BUFFER_TOO_SMALL);
  CHECK(memcmp(before, y, sizeof y) == 0); /* untouched on failure */
  EXPECT(th_head_eval_params(h, NAN, y, n), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_eval_params(h, INFINITY, y, n), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_eval_params(h, 0.2, NULL, n), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_eval_params(NULL, 0.2, y, n), TH_STATUS_NULL_ARGUMENT);
  CHECK(memcmp(before, y, sizeof y) == 0);

  CHECK(th_measure_count() == 7);
  CHECK(strcmp(th_measure_name(0), "lip_aperture_mm") == 0);
  CHECK(th_measure_name(6) != NULL && th_measure_name(7) == NULL);
  OK(th_head_eval_measures(h, 0.07, m, 16));
  CHECK(m[0] > 5.0f); /* lips apart in [a] */
  OK(th_head_eval_measures(h, 0.2, m, 7));
  CHECK(m[0] < 1.0f); /* closed in [p] */
  EXPECT(th_head_eval_measures(h, 0.2, m, 6), TH_STATUS_BUFFER_TOO_SMALL);
  EXPECT(th_head_eval_measures(h, NAN, m, 7), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_eval_measures(h, 0.2, NULL, 7), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_eval_measures(NULL, 0.2, m, 7), TH_STATUS_NULL_ARGUMENT);
}

static void meshes(th_head *h) {
  size_t count = 0, need = 0, v = 0, t = 0, k, i;
  char name[64], tiny[1];
  float *p, *nrm, *p2;
  uint32_t *idx;
  OK(th_head_mesh_count(h, &count));
  CHECK(count >= 4);
  EXPECT(th_head_mesh_count(h, NULL), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_mesh_count(NULL, &count), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_mesh_info(h, count, name, sizeof name, NULL, &v, &t), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_mesh_info(h, 0, tiny, sizeof tiny, &need, &v, &t), TH_STATUS_BUFFER_TOO_SMALL);
  EXPECT(th_head_mesh_info(NULL, 0, name, sizeof name, NULL, &v, &t), TH_STATUS_NULL_ARGUMENT);
  OK(th_head_mesh_info(h, 0, NULL, 0, &need, &v, &t)); /* counts only */
  for (k = 0; k < count; k++) {
    OK(th_head_mesh_info(h, k, name, sizeof name, &need, &v, &t));
    CHECK(v > 0 && t > 0 && need == strlen(name) + 1);
    idx = (uint32_t *)malloc(3 * t * sizeof *idx);
    p = (float *)malloc(3 * v * sizeof *p);
    p2 = (float *)malloc(3 * v * sizeof *p2);
    nrm = (float *)malloc(3 * v * sizeof *nrm);
    OK(th_head_mesh_indices(h, k, idx, 3 * t));
    for (i = 0; i < 3 * t; i++) CHECK(idx[i] < v);
    EXPECT(th_head_mesh_indices(h, k, idx, 3 * t - 1), TH_STATUS_BUFFER_TOO_SMALL);
    EXPECT(th_head_mesh_indices(h, k, NULL, 3 * t), TH_STATUS_NULL_ARGUMENT);
    EXPECT(th_head_mesh_indices(h, count, idx, 3 * t), TH_STATUS_INVALID_ARGUMENT);
    EXPECT(th_head_mesh_indices(NULL, k, idx, 3 * t), TH_STATUS_NULL_ARGUMENT);
    OK(th_head_mesh_positions(h, k, 0.07, p, 3 * v));
    OK(th_head_mesh_positions(h, k, 0.2, p2, 3 * v));
    for (i = 0; i < 3 * v; i++) CHECK(isfinite(p[i]) && fabsf(p[i]) < 500.0f);
    EXPECT(th_head_mesh_positions(h, k, 0.2, p2, 3 * v - 1), TH_STATUS_BUFFER_TOO_SMALL);
    EXPECT(th_head_mesh_positions(h, k, NAN, p2, 3 * v), TH_STATUS_INVALID_ARGUMENT);
    EXPECT(th_head_mesh_positions(h, k, 0.2, NULL, 3 * v), TH_STATUS_NULL_ARGUMENT);
    EXPECT(th_head_mesh_positions(NULL, k, 0.2, p2, 3 * v), TH_STATUS_NULL_ARGUMENT);
    OK(th_head_mesh_normals(h, k, 0.2, nrm, 3 * v));
    for (i = 0; i < v; i++) {
      float l = nrm[3 * i] * nrm[3 * i] + nrm[3 * i + 1] * nrm[3 * i + 1] + nrm[3 * i + 2] * nrm[3 * i + 2];
      CHECK(fabsf(l - 1.0f) < 1e-3f || l == 0.0f);
    }
    EXPECT(th_head_mesh_normals(h, k, 0.2, nrm, 2), TH_STATUS_BUFFER_TOO_SMALL);
    EXPECT(th_head_mesh_normals(h, k, INFINITY, nrm, 3 * v), TH_STATUS_INVALID_ARGUMENT);
    EXPECT(th_head_mesh_normals(h, count, 0.2, nrm, 3 * v), TH_STATUS_INVALID_ARGUMENT);
    EXPECT(th_head_mesh_normals(NULL, k, 0.2, nrm, 3 * v), TH_STATUS_NULL_ARGUMENT);
    free(idx);
    free(p);
    free(p2);
    free(nrm);
  }
}

static void rendering(th_head *h, const char *out_dir, const char *wav) {
  th_render_options o = TH_RENDER_OPTIONS_INIT;
  th_render_options d = th_render_options_default();
  th_dump_options dump = TH_DUMP_OPTIONS_INIT;
  uint32_t w = 0, ht = 0;
  size_t stride, len, x, y;
  unsigned char *rgba;
  uint64_t frames = 0;
  char path[1024];
  long differ = 0;
  CHECK(o.width == d.width && o.height == d.height && o.samples == d.samples &&
        o.background_rgb == d.background_rgb && o.frames_in_flight == d.frames_in_flight);
  EXPECT(th_head_render(h, 0.1, NULL, 0, 0), TH_STATUS_NO_RENDERER);
  EXPECT(th_head_render_size(h, &w, &ht), TH_STATUS_NO_RENDERER);
  EXPECT(th_head_set_view(h, TH_VIEW_PROFILE), TH_STATUS_NO_RENDERER);
  {
    /* One field at a time set to a bad value (then to the good one the rest of the test uses). */
    struct { uint32_t *field, bad, good, status; } bad[] = {
        {&o.width, 0, 64, TH_STATUS_INVALID_ARGUMENT},
        {&o.height, 0, 48, TH_STATUS_INVALID_ARGUMENT},
        {&o.samples, 3, 1, TH_STATUS_INVALID_ARGUMENT},
        {&o.view, 99, TH_VIEW_FRONT, TH_STATUS_INVALID_ARGUMENT},
        {&o.background_rgb, 0x1000000, 0x202020, TH_STATUS_INVALID_ARGUMENT},
        {&o.frames_in_flight, 0, 3, TH_STATUS_INVALID_ARGUMENT},
        {&o.struct_size, 0, sizeof o, TH_STATUS_STRUCT_SIZE},
    };
    size_t i;
    for (i = 0; i < sizeof bad / sizeof bad[0]; i++) {
      *bad[i].field = bad[i].bad;
      EXPECT(th_head_attach_renderer(h, &o), (th_status)bad[i].status);
      *bad[i].field = bad[i].good;
    }
  }
  EXPECT(th_head_attach_renderer(NULL, &o), TH_STATUS_NULL_ARGUMENT);
  OK(th_head_attach_renderer(h, &o));
  OK(th_head_render_size(h, &w, &ht));
  CHECK(w == 64 && ht == 48);
  EXPECT(th_head_render_size(h, NULL, &ht), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_render_size(NULL, &w, &ht), TH_STATUS_NULL_ARGUMENT);

  stride = w * 4 + 16; /* padded rows */
  len = stride * ht;
  rgba = (unsigned char *)calloc(len, 1);
  EXPECT(th_head_render(h, 0.1, rgba, len, w * 4 - 1), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_render(h, 0.1, rgba, stride * (ht - 1) + w * 4 - 1, stride), TH_STATUS_BUFFER_TOO_SMALL);
  EXPECT(th_head_render(h, NAN, rgba, len, stride), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_render(h, 0.1, NULL, len, stride), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_render(NULL, 0.1, rgba, len, stride), TH_STATUS_NULL_ARGUMENT);
  OK(th_head_render(h, 0.1, rgba, stride * (ht - 1) + w * 4, stride));
  for (y = 0; y < ht; y++) {
    for (x = 0; x < w; x++) {
      const unsigned char *px = rgba + y * stride + 4 * x;
      if (px[0] != 0x20 || px[1] != 0x20 || px[2] != 0x20) differ++;
    }
    CHECK(rgba[y * stride + w * 4] == 0); /* padding untouched */
  }
  CHECK(differ > (long)(w * ht) / 10); /* the head covers part of the image */
  EXPECT(th_head_set_view(h, 42), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_set_view(NULL, TH_VIEW_FRONT), TH_STATUS_NULL_ARGUMENT);
  OK(th_head_set_view(h, TH_VIEW_CUTAWAY));
  OK(th_head_render(h, 0.2, rgba, len, stride));
  {
    /* Pipelined: frames come back in order and equal th_head_render's. */
    unsigned char *a2 = (unsigned char *)calloc(len, 1), *b2 = (unsigned char *)calloc(len, 1);
    double tt = -1;
    EXPECT(th_head_render_receive(h, a2, len, stride, &tt), TH_STATUS_INVALID_ARGUMENT); /* none */
    EXPECT(th_head_render_submit(h, NAN), TH_STATUS_INVALID_ARGUMENT);
    EXPECT(th_head_render_submit(NULL, 0.1), TH_STATUS_NULL_ARGUMENT);
    OK(th_head_render(h, 0.3, b2, len, stride));
    OK(th_head_render_submit(h, 0.1));
    OK(th_head_render_submit(h, 0.3));
    OK(th_head_render_submit(h, 0.35));
    EXPECT(th_head_render_submit(h, 0.36), TH_STATUS_INVALID_ARGUMENT); /* 3 in flight */
    EXPECT(th_head_render_receive(h, a2, stride * (ht - 1), stride, &tt), TH_STATUS_BUFFER_TOO_SMALL);
    EXPECT(th_head_render_receive(h, a2, len, w * 4 - 1, &tt), TH_STATUS_INVALID_ARGUMENT);
    EXPECT(th_head_render_receive(h, NULL, len, stride, &tt), TH_STATUS_NULL_ARGUMENT);
    EXPECT(th_head_render_receive(NULL, a2, len, stride, &tt), TH_STATUS_NULL_ARGUMENT);
    CHECK(tt == -1);
    OK(th_head_render_receive(h, a2, len, stride, &tt));
    CHECK(tt == 0.1);
    OK(th_head_render_receive(h, a2, len, stride, NULL));
    CHECK(memcmp(a2, b2, len) == 0);
    OK(th_head_render_receive(h, a2, len, stride, &tt));
    CHECK(tt == 0.35);
    EXPECT(th_head_render_receive(h, a2, len, stride, &tt), TH_STATUS_INVALID_ARGUMENT);
    free(a2);
    free(b2);
  }
  OK(th_head_detach_renderer(h));
  EXPECT(th_head_render_submit(h, 0.1), TH_STATUS_NO_RENDERER);
  EXPECT(th_head_detach_renderer(NULL), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_render(h, 0.1, rgba, len, stride), TH_STATUS_NO_RENDERER);
  free(rgba);

  dump.render.width = 32;
  dump.render.height = 24;
  dump.render.samples = 1;
  dump.fps = 25.0;
  EXPECT(th_head_dump(h, &dump, &frames), TH_STATUS_NULL_ARGUMENT); /* no output */
  snprintf(path, sizeof path, "%s/abi.y4m", out_dir);
  dump.output = path;
  dump.output_len = strlen(path);
  dump.fps = NAN;
  EXPECT(th_head_dump(h, &dump, &frames), TH_STATUS_INVALID_ARGUMENT);
  dump.fps = 25.0;
  dump.duration = -1.0;
  EXPECT(th_head_dump(h, &dump, &frames), TH_STATUS_INVALID_ARGUMENT);
  dump.duration = 0.0;
  dump.render.struct_size = 3;
  EXPECT(th_head_dump(h, &dump, &frames), TH_STATUS_STRUCT_SIZE);
  dump.render.struct_size = sizeof dump.render;
  EXPECT(th_head_dump(h, NULL, &frames), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_dump(NULL, &dump, &frames), TH_STATUS_NULL_ARGUMENT);
  CHECK(frames == 0);
  OK(th_head_dump(h, &dump, &frames));
  CHECK(frames == 10); /* 0.4 s at 25 fps */
  dump.audio = wav; /* 0.1 s: the dump lasts to the later of the source's and its end */
  dump.audio_len = strlen(wav);
  OK(th_head_dump(h, &dump, &frames));
  CHECK(frames == 10);
  dump.audio = "/nonexistent.wav";
  dump.audio_len = strlen(dump.audio);
  EXPECT(th_head_dump(h, &dump, &frames), TH_STATUS_IO);
  CHECK(frames == 10);
}

static void audio_and_tts(th_head *h, const char *wav, const char *labels) {
  th_audio *a = NULL;
  uint32_t rate = 0, ch = 0;
  size_t frames = 0, i;
  float *buf, m[8], lo = 1e9f, hi = -1e9f;
  int16_t *pcm;
  double hz = 0;
  th_status s;
  EXPECT(th_wav_load(NULL, 3, &a), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_wav_load(S(wav), NULL), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_wav_load(wav, 0, &a), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_wav_load("\xff.wav", 5, &a), TH_STATUS_INVALID_UTF8);
  EXPECT(th_wav_load(S("/nonexistent.wav"), &a), TH_STATUS_IO);
  EXPECT(th_wav_load(S(labels), &a), TH_STATUS_PARSE);
  CHECK(a == NULL);
  OK(th_wav_load(S(wav), &a));
  OK(th_audio_info(a, &rate, &ch, &frames));
  CHECK(rate == 16000 && ch == 2 && frames == 1600);
  OK(th_audio_info(a, NULL, NULL, NULL));
  EXPECT(th_audio_info(NULL, &rate, &ch, &frames), TH_STATUS_NULL_ARGUMENT);
  buf = (float *)malloc(frames * ch * sizeof *buf);
  pcm = (int16_t *)malloc(frames * ch * sizeof *pcm);
  OK(th_audio_samples(a, buf, frames * ch));
  CHECK(buf[0] == 0.5f && buf[1] == -0.25f && buf[2 * frames - 1] == -0.25f);
  EXPECT(th_audio_samples(a, buf, frames * ch - 1), TH_STATUS_BUFFER_TOO_SMALL);
  EXPECT(th_audio_samples(a, NULL, frames * ch), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_audio_samples(NULL, buf, frames * ch), TH_STATUS_NULL_ARGUMENT);
  OK(th_audio_samples_i16(a, pcm, frames * ch));
  CHECK(pcm[0] == 16384 && pcm[1] == -8192);
  EXPECT(th_audio_samples_i16(a, pcm, 1), TH_STATUS_BUFFER_TOO_SMALL);
  EXPECT(th_audio_samples_i16(a, NULL, frames * ch), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_audio_samples_i16(NULL, pcm, frames * ch), TH_STATUS_NULL_ARGUMENT);
  th_audio_free(a);
  th_audio_free(NULL);
  free(buf);
  free(pcm);

  a = NULL;
  EXPECT(th_head_speak(NULL, S("hello"), NULL, 0, &a), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_speak(h, NULL, 5, NULL, 0, &a), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_head_speak(h, "hello", 0, NULL, 0, &a), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_speak(h, "\xff", 1, NULL, 0, &a), TH_STATUS_INVALID_UTF8);
  EXPECT(th_head_speak(h, "a\0b", 3, NULL, 0, &a), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_speak(h, S("hello"), "\xff", 1, &a), TH_STATUS_INVALID_UTF8);
  EXPECT(th_head_speak(h, S("hello"), NULL, 0, NULL), TH_STATUS_NULL_ARGUMENT);
  s = th_head_speak(h, S("hello"), "e\0n", 3, &a); /* a NUL inside the voice */
  CHECK(s == TH_STATUS_INVALID_ARGUMENT);
  CHECK(a == NULL);
  EXPECT(th_head_speak(h, S("hello"), S("no-such-voice"), &a), TH_STATUS_TTS);
  CHECK(a == NULL && last_error_has("no-such-voice"));
  OK(th_head_speak(h, S("a papa"), S("en"), &a));
  CHECK(a != NULL);
  OK(th_audio_info(a, &rate, &ch, &frames));
  CHECK(rate == 22050 && ch == 1 && frames > rate / 4);
  OK(th_head_horizon(h, &hz, NULL));
  CHECK(isinf(hz) && hz > 0);
  for (i = 0; i < 100; i++) {
    OK(th_head_eval_measures(h, (double)frames / rate * i / 100.0, m, 8));
    if (m[0] < lo) lo = m[0];
    if (m[0] > hi) hi = m[0];
  }
  CHECK(lo < 1.0f && hi > 4.0f); /* the lips close for [p] and open for [a] */
  /* The same text again, also after another voice: the same samples, to the bit. */
  {
    size_t first = frames, k;
    int16_t *want = (int16_t *)malloc(first * sizeof *want), *got = NULL;
    OK(th_audio_samples_i16(a, want, first));
    th_audio_free(a);
    for (k = 0; k < 3; k++) {
      a = NULL;
      if (k == 1) {
        OK(th_head_speak(h, S("hej"), S("sv"), &a));
        th_audio_free(a);
      }
      OK(th_head_speak(h, S("a papa"), S("en"), &a));
      OK(th_audio_info(a, &rate, &ch, &frames));
      CHECK(frames == first);
      if (frames == first) {
        got = (int16_t *)malloc(frames * sizeof *got);
        OK(th_audio_samples_i16(a, got, frames));
        CHECK(memcmp(got, want, frames * sizeof *got) == 0);
        free(got);
      }
      th_audio_free(a);
    }
    free(want);
  }
}

/* A 32-bit float WAV whose third sample is NaN, written here from the RIFF layout: an error
 * naming the sample, not NaN handed back. */
static void nan_wav(const char *out_dir) {
  static const unsigned char header[44] = {
      'R', 'I', 'F', 'F', 52, 0, 0, 0, 'W', 'A', 'V', 'E', 'f', 'm', 't', ' ', 16, 0, 0, 0,
      3, 0, 1, 0, 0x40, 0x1f, 0, 0, 0, 0x7d, 0, 0, 4, 0, 32, 0, 'd', 'a', 't', 'a', 16, 0, 0, 0};
  float samples[4] = {0.5f, -0.5f, 0.0f, 0.25f};
  char path[4096];
  th_audio *a = NULL;
  FILE *f;
  samples[2] = NAN;
  snprintf(path, sizeof path, "%s/nan.wav", out_dir);
  f = fopen(path, "wb");
  CHECK(f != NULL);
  if (f == NULL) return;
  CHECK(fwrite(header, 1, sizeof header, f) == sizeof header);
  CHECK(fwrite(samples, sizeof samples[0], 4, f) == 4);
  fclose(f);
  EXPECT(th_wav_load(path, strlen(path), &a), TH_STATUS_PARSE);
  CHECK(a == NULL && last_error_has("sample 2 (frame 2, channel 0) is NaN"));
}

/* Standard weights of the state and the UDP sender (VMC over OSC), received here. */
static void weights(th_head *h) {
  size_t n = 0, i;
  float arkit[52], oculus[15], az[1], small[3], sum = 0, at_a, at_p;
  int pp = 1, best = 0, jaw = -1, fd;
  struct sockaddr_in addr;
  socklen_t alen = sizeof addr;
  char url[64], packet[8192];
  uint32_t standards[2] = {TH_WEIGHTS_ARKIT, TH_WEIGHTS_OCULUS};
  th_sender *s = NULL;
  struct timeval tv = {2, 0};
  ssize_t got;

  OK(th_weights_channel_count(TH_WEIGHTS_ARKIT, &n));
  CHECK(n == 52);
  OK(th_weights_channel_count(TH_WEIGHTS_OCULUS, &n));
  CHECK(n == 15);
  OK(th_weights_channel_count(TH_WEIGHTS_AZURE, &n));
  CHECK(n == 1);
  EXPECT(th_weights_channel_count(7, &n), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_weights_channel_count(TH_WEIGHTS_ARKIT, NULL), TH_STATUS_NULL_ARGUMENT);
  CHECK(strcmp(th_weights_channel_name(TH_WEIGHTS_ARKIT, 0), "eyeBlinkLeft") == 0);
  CHECK(strcmp(th_weights_channel_name(TH_WEIGHTS_ARKIT, 51), "tongueOut") == 0);
  CHECK(strcmp(th_weights_channel_name(TH_WEIGHTS_OCULUS, 1), "PP") == 0);
  CHECK(strcmp(th_weights_channel_name(TH_WEIGHTS_AZURE, 0), "azure_viseme") == 0);
  CHECK(th_weights_channel_name(TH_WEIGHTS_ARKIT, 52) == NULL);
  CHECK(th_weights_channel_name(9, 0) == NULL);
  for (i = 0; i < 52; i++)
    if (strcmp(th_weights_channel_name(TH_WEIGHTS_ARKIT, i), "jawOpen") == 0) jaw = (int)i;
  CHECK(jaw >= 0);

  /* /apa/: the jaw opens for the vowel and PP wins in the closure. */
  OK(th_head_clear(h));
  OK(th_head_set_source(h, TH_SOURCE_PHONEMES));
  OK(th_head_push_phoneme(h, S("a"), 0.0, 0.2));
  OK(th_head_push_phoneme(h, S("p"), 0.2, 0.1));
  OK(th_head_push_phoneme(h, S("a"), 0.3, 0.2));
  OK(th_head_finish(h, 0.5));
  OK(th_head_eval_weights(h, TH_WEIGHTS_ARKIT, 0.1, arkit, 52));
  at_a = arkit[jaw];
  OK(th_head_eval_weights(h, TH_WEIGHTS_ARKIT, 0.25, arkit, 52));
  at_p = arkit[jaw];
  CHECK(at_a > at_p);
  for (i = 0; i < 52; i++) CHECK(arkit[i] >= 0 && arkit[i] <= 1);
  OK(th_head_eval_weights(h, TH_WEIGHTS_OCULUS, 0.25, oculus, 15));
  for (i = 0; i < 15; i++) {
    sum += oculus[i];
    if (oculus[i] > oculus[best]) best = (int)i;
  }
  CHECK(fabsf(sum - 1.0f) < 1e-4f);
  CHECK(best == pp);
  OK(th_head_eval_weights(h, TH_WEIGHTS_AZURE, 0.25, az, 1));
  CHECK(az[0] == 21.0f); /* p_b_m */
  small[0] = -1;
  EXPECT(th_head_eval_weights(h, TH_WEIGHTS_ARKIT, 0.1, small, 3), TH_STATUS_BUFFER_TOO_SMALL);
  CHECK(small[0] == -1); /* outputs only on success */
  EXPECT(th_head_eval_weights(h, 5, 0.1, arkit, 52), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_eval_weights(h, TH_WEIGHTS_ARKIT, NAN, arkit, 52), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_eval_weights(NULL, TH_WEIGHTS_ARKIT, 0.1, arkit, 52), TH_STATUS_NULL_ARGUMENT);

  /* The sender, to a socket of ours on localhost. */
  fd = socket(AF_INET, SOCK_DGRAM, 0);
  CHECK(fd >= 0);
  memset(&addr, 0, sizeof addr);
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  CHECK(bind(fd, (struct sockaddr *)&addr, sizeof addr) == 0);
  CHECK(getsockname(fd, (struct sockaddr *)&addr, &alen) == 0);
  CHECK(setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv) == 0);
  snprintf(url, sizeof url, "osc://127.0.0.1:%u", (unsigned)ntohs(addr.sin_port));
  EXPECT(th_sender_new(h, S("udp://x:1"), standards, 2, &s), TH_STATUS_INVALID_ARGUMENT);
  CHECK(last_error_has("udp://x:1"));
  EXPECT(th_sender_new(h, S(url), standards, 0, &s), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_sender_new(h, S(url), standards, 2, NULL), TH_STATUS_NULL_ARGUMENT);
  CHECK(s == NULL);
  OK(th_sender_new(h, S(url), standards, 2, &s));
  OK(th_sender_send(s, h, 0.25));
  EXPECT(th_sender_send(NULL, h, 0.25), TH_STATUS_NULL_ARGUMENT);
  EXPECT(th_sender_send(s, NULL, 0.25), TH_STATUS_NULL_ARGUMENT);
  got = recv(fd, packet, sizeof packet, 0);
  CHECK(got > 16);
  if (got > 16) {
    CHECK(memcmp(packet, "#bundle", 8) == 0);
    /* The first Blend/Val after OK and T: /VMC/Ext/Blend/Val ,sf "eyeBlinkLeft". */
    {
      const char *want = "/VMC/Ext/Blend/Val";
      int found = 0;
      ssize_t k;
      for (k = 0; k + 18 < got; k++)
        if (memcmp(packet + k, want, 18) == 0) found++;
      CHECK(found == 52 + 15);
    }
  }
  th_sender_free(s);
  th_sender_free(NULL);
  close(fd);
}

/* SSML to eSpeak NG as SSML, and vendor timing (Azure visemes, word timestamps) from memory. */
static void vendor_timing(th_head *h) {
  static const char azure[] =
      "[{\"VisemeId\":0,\"AudioOffset\":0},{\"VisemeId\":21,\"AudioOffset\":1000000},"
      "{\"VisemeId\":2,\"AudioOffset\":2000000},{\"VisemeId\":0,\"AudioOffset\":4000000}]";
  static const char words[] = "[{\"word\":\"papa\",\"start\":0.1,\"end\":0.6}]";
  float m[8];
  double hz;
  th_audio *a = NULL;
  uint32_t rate = 0, ch = 0;
  size_t frames = 0, plain_frames = 0;
  OK(th_head_load_timing(h, S(azure), S("azure"), NULL, 0));
  OK(th_head_eval_measures(h, 0.15, m, 8));
  CHECK(m[0] < 0.5f); /* viseme 21 (p b m): lips closed */
  OK(th_head_eval_measures(h, 0.3, m, 8));
  CHECK(m[0] > 3.0f); /* viseme 2 (ɑ): open */
  OK(th_head_horizon(h, &hz, NULL));
  EXPECT(th_head_load_timing(h, S("[{\"VisemeId\":1,\"AudioOffset\":5},{\"VisemeId\":1}]"), S("azure"),
                             NULL, 0),
         TH_STATUS_PARSE);
  CHECK(last_error_has("entry 2"));
  EXPECT(th_head_load_timing(h, S(azure), S("nope"), NULL, 0), TH_STATUS_INVALID_ARGUMENT);
  EXPECT(th_head_load_timing(h, NULL, 3, S("azure"), NULL, 0), TH_STATUS_NULL_ARGUMENT);
  OK(th_head_load_timing(h, S(words), S("words"), S("en")));
  {
    float lo = 1e9f, hi = 0.0f;
    int i;
    for (i = 0; i <= 50; i++) {
      OK(th_head_eval_measures(h, 0.1 + 0.5 * i / 50.0, m, 8));
      if (m[0] < lo) lo = m[0];
      if (m[0] > hi) hi = m[0];
    }
    CHECK(lo < 1.0f && hi > 3.0f); /* "papa" phonemised: the lips close and open */
  }

  OK(th_head_speak(h, S("Hello world"), S("en"), &a));
  OK(th_audio_info(a, &rate, &ch, &plain_frames));
  th_audio_free(a);
  a = NULL;
  OK(th_head_speak_ssml(h, S("Hello <break time=\"500ms\"/> world"), S("en"), &a));
  OK(th_audio_info(a, &rate, &ch, &frames));
  CHECK(frames > plain_frames + rate * 4 / 10); /* the break, not the markup read aloud */
  th_audio_free(a);
  a = NULL;
  EXPECT(th_head_speak(h, S("<speak>Hello <break time=\"5 world</speak>"), S("en"), &a),
         TH_STATUS_INVALID_ARGUMENT);
  CHECK(a == NULL && last_error_has("byte 13"));
}

int main(int argc, char **argv) {
  struct log_count log = {0, 0};
  th_head *h = NULL;
  if (argc < 7) {
    fprintf(stderr, "usage: %s MODEL MAPPING TRACK LABELS WAV OUT_DIR [render]\n", argv[0]);
    return 2;
  }
  EXPECT(th_set_log_callback(on_log, &log, 99), TH_STATUS_INVALID_ARGUMENT);
  OK(th_set_log_callback(on_log, &log, TH_LOG_DEBUG));
  versions();
  last_error();
  CHECK(log.messages > 0); /* failures are logged at TH_LOG_DEBUG */
  options_and_creation(argv[1], argv[2]);
  OK(th_head_new(TH_ABI_VERSION, NULL, &h));
  mapping_track_source(h, argv[2], argv[3], argv[4]);
  phonemes(h, &log);
  parameters_and_measures(h);
  meshes(h);
  if (argc > 7 && strcmp(argv[7], "render") == 0) rendering(h, argv[6], argv[5]);
  audio_and_tts(h, argv[5], argv[4]);
  vendor_timing(h);
  nan_wav(argv[6]);
  weights(h);
  th_head_free(h);
  OK(th_set_log_callback(NULL, NULL, 0));
  if (failures) {
    fprintf(stderr, "%d checks failed\n", failures);
    return 1;
  }
  printf("abi_test: all checks passed\n");
  return 0;
}
