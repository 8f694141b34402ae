/* dialogue.c: the loop of a dialogue system. Phonemes arrive as the speech synthesiser
 * produces them (here read from an MBROLA .pho file, as from a TTS that runs a little ahead
 * of playback); the head renders frames at 60 Hz on the audio clock and writes them as Y4M.
 *
 * Usage: dialogue LABELS.pho OUT.y4m [--no-render]
 * Build: cc dialogue.c $(pkg-config --cflags --libs talkinghead) -o dialogue
 *
 * (eSpeak NG through the library is not in this version of the C API; a TTS of your own
 * pushes its phoneme events the same way as this file's reader.) */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <talkinghead.h>

#define FPS 60
#define WIDTH 160
#define HEIGHT 120
#define MAX_PHONES 4096

struct phone {
  char ipa[16];
  double onset, duration;
};

static int fail(const char *what) {
  char m[512];
  th_last_error_message(m, sizeof m, NULL);
  fprintf(stderr, "dialogue: %s: %s\n", what, m);
  return 1;
}

/* SAMPA to IPA for the symbols that differ (single-letter ones like a e i o u p t k s m n l
 * are the same in both). */
static const char *ipa_of(const char *sampa) {
  static const char *table[][2] = {
      {"@", "ə"}, {"E", "ɛ"}, {"O", "ɔ"}, {"I", "ɪ"}, {"U", "ʊ"}, {"A", "ɑ"}, {"{", "æ"},
      {"V", "ʌ"}, {"Q", "ɒ"}, {"S", "ʃ"}, {"Z", "ʒ"}, {"T", "θ"}, {"D", "ð"}, {"N", "ŋ"},
      {"tS", "tʃ"}, {"dZ", "dʒ"}, {"r\\", "ɹ"}, {"3", "ɜ"}, {"i:", "iː"}, {"u:", "uː"},
  };
  size_t i;
  for (i = 0; i < sizeof table / sizeof table[0]; i++)
    if (strcmp(sampa, table[i][0]) == 0) return table[i][1];
  return sampa;
}

/* Reads an MBROLA .pho file: `phone duration_ms [pitch points]`, `;` comments. */
static size_t read_pho(const char *path, struct phone *out, size_t max) {
  FILE *f = fopen(path, "r");
  char line[512], sym[16];
  double ms, t = 0;
  size_t n = 0;
  if (!f) return 0;
  while (n < max && fgets(line, sizeof line, f)) {
    if (line[0] == ';' || sscanf(line, "%15s %lf", sym, &ms) != 2 || !(ms > 0)) continue;
    snprintf(out[n].ipa, sizeof out[n].ipa, "%s", ipa_of(sym));
    out[n].onset = t;
    out[n].duration = ms / 1000.0;
    t += ms / 1000.0;
    n++;
  }
  fclose(f);
  return n;
}

/* RGBA (sRGB) to Y'CbCr 4:2:0 (BT.601, full range), one Y4M frame. */
static void write_frame(FILE *out, const unsigned char *rgba, unsigned char *planes) {
  unsigned char *yp = planes, *up = planes + WIDTH * HEIGHT, *vp = up + WIDTH * HEIGHT / 4;
  int x, y;
  for (y = 0; y < HEIGHT; y++)
    for (x = 0; x < WIDTH; x++) {
      const unsigned char *p = rgba + 4 * (y * WIDTH + x);
      yp[y * WIDTH + x] = (unsigned char)(0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2] + 0.5);
    }
  for (y = 0; y < HEIGHT / 2; y++)
    for (x = 0; x < WIDTH / 2; x++) {
      const unsigned char *p = rgba + 4 * (2 * y * WIDTH + 2 * x);
      double r = p[0], g = p[1], b = p[2];
      up[y * WIDTH / 2 + x] = (unsigned char)(128.0 - 0.168736 * r - 0.331264 * g + 0.5 * b + 0.5);
      vp[y * WIDTH / 2 + x] = (unsigned char)(128.0 + 0.5 * r - 0.418688 * g - 0.081312 * b + 0.5);
    }
  fputs("FRAME\n", out);
  fwrite(planes, 1, WIDTH * HEIGHT * 3 / 2, out);
}

int main(int argc, char **argv) {
  static struct phone phones[MAX_PHONES];
  th_head *head = NULL;
  th_render_options ro = TH_RENDER_OPTIONS_INIT;
  unsigned char *rgba, *planes;
  size_t n, next = 0;
  double end, horizon = 0, lookahead = 0, tts_lead = 0.25;
  float measures[16];
  long frames, i;
  int render = !(argc > 3 && strcmp(argv[3], "--no-render") == 0);
  FILE *out;
  if (argc < 3) {
    fprintf(stderr, "usage: %s LABELS.pho OUT.y4m [--no-render]\n", argv[0]);
    return 2;
  }
  n = read_pho(argv[1], phones, MAX_PHONES);
  if (n == 0) {
    fprintf(stderr, "dialogue: %s: no phones\n", argv[1]);
    return 1;
  }
  end = phones[n - 1].onset + phones[n - 1].duration;
  if (th_head_new(TH_ABI_VERSION, NULL, &head) != TH_STATUS_OK) return fail("th_head_new");
  if (render) {
    ro.width = WIDTH;
    ro.height = HEIGHT;
    if (th_head_attach_renderer(head, &ro) != TH_STATUS_OK) return fail("th_head_attach_renderer");
  }
  if (th_head_horizon(head, &horizon, &lookahead) != TH_STATUS_OK) return fail("th_head_horizon");
  tts_lead += lookahead; /* the synthesiser runs ahead of playback by more than the look-ahead */
  out = fopen(argv[2], "wb");
  if (!out) return fail(argv[2]);
  fprintf(out, "YUV4MPEG2 W%d H%d F%d:1 Ip A1:1 C420jpeg\n", WIDTH, HEIGHT, FPS);
  rgba = (unsigned char *)malloc(WIDTH * HEIGHT * 4);
  planes = (unsigned char *)malloc(WIDTH * HEIGHT * 3 / 2);
  frames = (long)ceil(end * FPS - 1e-9);
  for (i = 0; i < frames; i++) {
    double t = (double)i / FPS; /* the audio clock: what the listener hears now */
    /* Phonemes the synthesiser has produced by now. */
    while (next < n && phones[next].onset <= t + tts_lead) {
      if (th_head_push_phoneme(head, phones[next].ipa, strlen(phones[next].ipa), phones[next].onset,
                               phones[next].duration) != TH_STATUS_OK)
        return fail("th_head_push_phoneme");
      next++;
    }
    if (next == n && th_head_horizon(head, &horizon, NULL) == TH_STATUS_OK && isfinite(horizon) &&
        th_head_finish(head, end) != TH_STATUS_OK)
      return fail("th_head_finish");
    if (render) {
      if (th_head_render(head, t, rgba, WIDTH * HEIGHT * 4, WIDTH * 4) != TH_STATUS_OK) return fail("th_head_render");
    } else {
      if (th_head_eval_measures(head, t, measures, 16) != TH_STATUS_OK) return fail("th_head_eval_measures");
      /* lip opening as grey */
      memset(rgba, measures[0] >= 0.0f && measures[0] < 25.0f ? (int)(measures[0] * 10.0f) : 0, WIDTH * HEIGHT * 4);
    }
    write_frame(out, rgba, planes);
    th_head_advance(head, t); /* what is behind the clock can go */
  }
  fclose(out);
  free(rgba);
  free(planes);
  th_head_free(head);
  printf("dialogue: wrote %ld frames (%s)\n", frames, render ? "rendered" : "no rendering");
  return 0;
}
