/* Layers and callback sources through the C ABI, and a dump of a track for the Rust side to
 * compare bit for bit with the library's (and so with the CLI's) render of the same input.
 * Usage: layer_test TRACK.tsv OUT.rgba
 * Prints "frames N" (the dump's frame count) and exits 0 when every check passes. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"


#define MAXP 64

/* The index of parameter `name`, or -1. */
static int param_index(th_head *h, const char *name) {
  size_t n = 0, i;
  OK(th_head_parameter_count(h, &n));
  for (i = 0; i < n; i++) {
    char buf[128];
    if (th_head_parameter_info(h, i, buf, sizeof buf, NULL, NULL, NULL) != TH_STATUS_OK) continue;
    if (strcmp(buf, name) == 0) return (int)i;
  }
  return -1;
}

struct ramp {
  int jaw;
  int calls;
};

/* A callback source: jaw_open = t / 2. */
static void jaw_ramp(void *user, double t, float *values, size_t count) {
  struct ramp *r = (struct ramp *)user;
  r->calls++;
  if (r->jaw >= 0 && (size_t)r->jaw < count) values[r->jaw] = (float)(t / 2.0);
}

int main(int argc, char **argv) {
  th_head *h = NULL;
  float plain[MAXP], layered[MAXP], m[16];
  int round, jaw;
  size_t n = 0;
  struct ramp ramp;
  th_dump_options dump = TH_DUMP_OPTIONS_INIT;
  uint64_t frames = 0;
  if (argc < 3) {
    fprintf(stderr, "usage: %s TRACK.tsv OUT.rgba\n", argv[0]);
    return 2;
  }
  OK(th_head_new(TH_ABI_VERSION, NULL, &h));
  OK(th_head_parameter_count(h, &n));
  CHECK(n <= MAXP);
  round = param_index(h, "lip_rounding");
  jaw = param_index(h, "jaw_open");
  CHECK(round >= 0 && jaw >= 0);

  /* /apa/: an offset on lip_rounding and one opening the jaw. */
  OK(th_head_push_phoneme(h, S("a"), 0.0, 0.15));
  OK(th_head_push_phoneme(h, S("p"), 0.15, 0.1));
  OK(th_head_push_phoneme(h, S("a"), 0.25, 0.15));
  OK(th_head_finish(h, 0.4));
  OK(th_head_eval_params(h, 0.05, plain, n));
  OK(th_head_set_offset(h, S("round"), S("lip_rounding"), 0.3f));
  OK(th_head_set_offset(h, S("open"), S("jaw_open"), 0.4f));
  OK(th_head_eval_params(h, 0.05, layered, n));
  CHECK(fabsf(layered[round] - plain[round] - 0.3f) < 1e-5f);
  CHECK(fabsf(layered[jaw] - plain[jaw] - 0.4f) < 1e-5f);
  /* The closure constraint comes after the layers: the lips still close for /p/, and the
   * rounding (which it does not bound) keeps its offset. */
  OK(th_head_eval_measures(h, 0.2, m, 16));
  CHECK(m[0] < 1.0f); /* lip_aperture_mm */
  OK(th_head_eval_params(h, 0.2, layered, n));
  OK(th_head_remove_layer(h, S("open")));
  OK(th_head_eval_params(h, 0.2, plain, n));
  CHECK(fabsf(layered[round] - plain[round]) < 1e-6f);
  CHECK(th_head_remove_layer(h, S("open")) == TH_STATUS_INVALID_ARGUMENT);
  CHECK(th_head_set_offset(h, S("bad"), S("no_such_parameter"), 1.0f) ==
        TH_STATUS_UNKNOWN_PARAMETER);
  CHECK(th_head_set_offset(h, S("bad"), S("jaw_open"), NAN) == TH_STATUS_INVALID_ARGUMENT);
  CHECK(th_head_set_offset(NULL, S("x"), S("jaw_open"), 1.0f) == TH_STATUS_NULL_ARGUMENT);
  OK(th_head_clear_layers(h));

  /* A callback source, with a layer over it. */
  ramp.jaw = jaw;
  ramp.calls = 0;
  CHECK(th_head_set_callback_source(h, NULL, NULL, 1.0) == TH_STATUS_NULL_ARGUMENT);
  CHECK(th_head_set_callback_source(h, jaw_ramp, &ramp, 0.0) == TH_STATUS_INVALID_ARGUMENT);
  OK(th_head_set_callback_source(h, jaw_ramp, &ramp, 1.0));
  OK(th_head_eval_params(h, 0.5, plain, n));
  CHECK(fabsf(plain[jaw] - 0.25f) < 1e-6f && ramp.calls == 1);
  OK(th_head_set_offset(h, S("round"), S("lip_rounding"), 0.3f));
  OK(th_head_eval_params(h, 0.5, layered, n));
  CHECK(fabsf(layered[jaw] - 0.25f) < 1e-6f);
  CHECK(fabsf(layered[round] - plain[round] - 0.3f) < 1e-5f);
  OK(th_head_set_source(h, TH_SOURCE_PHONEMES));
  OK(th_head_set_source(h, TH_SOURCE_CALLBACK));

  /* Behaviour: off by default; a mood moves expression channels and the closure holds; a
   * gaze target points the eyes; the generators are deterministic for a seed; off again, the
   * head gives its plain values. */
  OK(th_head_clear_layers(h));
  OK(th_head_set_source(h, TH_SOURCE_PHONEMES));
  {
    float a[MAXP], b[MAXP];
    int smile = param_index(h, "smile"), eye_yaw = param_index(h, "eye_yaw"), i;
    CHECK(smile >= 0 && eye_yaw >= 0);
    OK(th_head_eval_params(h, 0.3, plain, n));
    CHECK(plain[smile] == 0.0f && plain[eye_yaw] == 0.0f);
    CHECK(th_head_set_behaviour(h, 0x10, 1) == TH_STATUS_INVALID_ARGUMENT);
    CHECK(th_head_set_mood(h, S("grumpy"), 1.0f, 0.0, 0.0) == TH_STATUS_INVALID_ARGUMENT);
    CHECK(th_head_set_mood(h, S("happy"), 2.0f, 0.0, 0.0) == TH_STATUS_INVALID_ARGUMENT);
    CHECK(th_head_set_gaze(h, 9, 0, 0, 0, 0.0) == TH_STATUS_INVALID_ARGUMENT);
    OK(th_head_set_mood(h, S("happy"), 1.0f, 0.0, 0.0));
    OK(th_head_eval_params(h, 0.3, a, n));
    CHECK(fabsf(a[smile] - 0.8f) < 1e-6f && a[jaw] == plain[jaw]);
    OK(th_head_eval_measures(h, 0.2, m, 16));
    CHECK(m[0] <= 0.5f); /* lip aperture at /p/ while smiling */
    OK(th_head_set_gaze(h, TH_GAZE_POINT, 600.0, 0.0, 600.0, 0.0));
    OK(th_head_eval_params(h, 0.3, a, n));
    CHECK(a[eye_yaw] == 1.0f);
    OK(th_head_set_behaviour(h, TH_BEHAVIOUR_ALL, 7));
    OK(th_head_eval_params(h, 0.31, a, n));
    OK(th_head_eval_params(h, 0.31, b, n));
    for (i = 0; i < (int)n; i++) CHECK(a[i] == b[i]);
    OK(th_head_disable_behaviour(h));
    OK(th_head_eval_params(h, 0.3, a, n));
    for (i = 0; i < (int)n; i++) CHECK(a[i] == plain[i]);
  }

  /* The track with the rounding offset, dumped for the comparison. */
  OK(th_head_set_offset(h, S("round"), S("lip_rounding"), 0.3f));
  OK(th_head_load_track(h, S(argv[1])));
  OK(th_head_set_source(h, TH_SOURCE_TRACK));
  dump.render.width = 48;
  dump.render.height = 32;
  dump.render.samples = 1;
  dump.fps = 25.0;
  dump.output = argv[2];
  dump.output_len = strlen(argv[2]);
  OK(th_head_dump(h, &dump, &frames));
  printf("frames %llu\n", (unsigned long long)frames);
  th_head_free(h);
  if (failures) {
    fprintf(stderr, "%d checks failed\n", failures);
    return 1;
  }
  return 0;
}
