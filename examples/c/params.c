/* params.c: drive a rig of your own from the articulatory parameters alone (no rendering).
 *
 * A dialogue system with its own character (bones and blendshapes in a game engine, a robot's
 * servos) asks the library for the parameters at each tick of its clock and maps them onto
 * its rig. Here the "rig" is a jaw bone angle and two blendshape weights, printed at 50 Hz.
 *
 * Build: cc params.c $(pkg-config --cflags --libs talkinghead) -o params */
#include <stdio.h>
#include <string.h>

#include <talkinghead.h>

#define MAX_PARAMS 64

static int fail(const char *what) {
  char m[512];
  if (th_last_error_message(m, sizeof m, NULL) != TH_STATUS_OK) m[0] = '\0';
  fprintf(stderr, "params: %s: %s\n", what, m);
  return 1;
}

/* Index of parameter `name`, or -1. */
static long find(th_head *h, size_t n, const char *name) {
  char buf[64];
  size_t i;
  for (i = 0; i < n; i++)
    if (th_head_parameter_info(h, i, buf, sizeof buf, NULL, NULL, NULL) == TH_STATUS_OK && strcmp(buf, name) == 0)
      return (long)i;
  return -1;
}

int main(void) {
  /* "hello": IPA, onset and duration in seconds, as a TTS would give them. */
  static const struct { const char *ipa; double onset, duration; } utterance[] = {
      {"h", 0.00, 0.08}, {"ə", 0.08, 0.07}, {"l", 0.15, 0.08}, {"oʊ", 0.23, 0.22}, {"_", 0.45, 0.15},
  };
  th_head *head = NULL;
  float y[MAX_PARAMS];
  size_t n = 0, i;
  long jaw, round, raise;
  int tick;
  if (th_head_new(TH_ABI_VERSION, NULL, &head) != TH_STATUS_OK) return fail("th_head_new");
  for (i = 0; i < sizeof utterance / sizeof utterance[0]; i++)
    if (th_head_push_phoneme(head, utterance[i].ipa, strlen(utterance[i].ipa), utterance[i].onset,
                             utterance[i].duration) != TH_STATUS_OK)
      return fail("th_head_push_phoneme");
  if (th_head_finish(head, 0.6) != TH_STATUS_OK) return fail("th_head_finish");
  if (th_head_parameter_count(head, &n) != TH_STATUS_OK || n > MAX_PARAMS) return fail("th_head_parameter_count");
  jaw = find(head, n, "jaw_open");
  round = find(head, n, "lip_rounding");
  raise = find(head, n, "tongue_tip_raise");
  if (jaw < 0 || round < 0 || raise < 0) return fail("parameter names");

  printf("t_s\tjaw_open\tjaw_bone_deg\tlip_rounding\tpucker_weight\ttongue_tip_raise\n");
  for (tick = 0; tick < 30; tick++) { /* a 50 Hz control loop */
    double t = tick / 50.0;
    float jaw_deg, pucker;
    if (th_head_eval_params(head, t, y, n) != TH_STATUS_OK) return fail("th_head_eval_params");
    jaw_deg = 22.0f * y[jaw];                 /* jaw_open 1 is the rig's widest opening */
    pucker = y[round] < 0 ? 0 : y[round];     /* a one-sided blendshape weight */
    printf("%.2f\t%.3f\t%.1f\t%.3f\t%.3f\t%.3f\n", t, y[jaw], jaw_deg, y[round], pucker, y[raise]);
  }
  th_head_free(head);
  return 0;
}
