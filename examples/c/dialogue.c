/* dialogue.c: the loop of a dialogue system. The utterance comes from eSpeak NG through the
 * library (text in, audio and phoneme events out, the events pushed into the head), or, when
 * no TTS is installed, from an MBROLA .pho file whose phonemes are pushed as they come, as a
 * TTS of your own running a little ahead of playback would push them. The head renders frames
 * at 60 Hz on the audio clock and writes them as Y4M (and the speech as OUT.y4m.wav).
 *
 * Usage: dialogue (LABELS.pho | "text to say") OUT.y4m [--no-render]
 * Build: cc dialogue.c $(pkg-config --cflags --libs talkinghead) -lm -o dialogue */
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
  if (th_last_error_message(m, sizeof m, NULL) != TH_STATUS_OK) m[0] = '\0';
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

/* Writes mono 16-bit PCM as a WAV file. */
static int write_wav(const char *path, const int16_t *pcm, size_t n, uint32_t rate) {
  FILE *f = fopen(path, "wb");
  unsigned char h[44];
  uint32_t data = (uint32_t)(n * 2), v;
  size_t i;
  if (!f) return 0;
  memcpy(h, "RIFF\0\0\0\0WAVEfmt \x10\0\0\0\x01\0\x01\0\0\0\0\0\0\0\0\0\x02\0\x10\0data\0\0\0\0", 44);
  v = 36 + data;
  for (i = 0; i < 4; i++) h[4 + i] = (unsigned char)(v >> (8 * i));
  for (i = 0; i < 4; i++) h[24 + i] = (unsigned char)(rate >> (8 * i));
  v = rate * 2;
  for (i = 0; i < 4; i++) h[28 + i] = (unsigned char)(v >> (8 * i));
  for (i = 0; i < 4; i++) h[40 + i] = (unsigned char)(data >> (8 * i));
  fwrite(h, 1, 44, f);
  for (i = 0; i < n; i++) {
    unsigned char b[2];
    b[0] = (unsigned char)(pcm[i] & 0xff);
    b[1] = (unsigned char)((pcm[i] >> 8) & 0xff);
    fwrite(b, 1, 2, f);
  }
  fclose(f);
  return 1;
}

/* Speaks `text` into the head and writes the audio to `wav_path`; returns its duration, s. */
static double speak(th_head *head, const char *text, const char *wav_path) {
  th_audio *audio = NULL;
  uint32_t rate = 0;
  size_t frames = 0;
  int16_t *pcm;
  double seconds;
  if (th_head_speak(head, text, strlen(text), "en", 2, &audio) != TH_STATUS_OK) return -1;
  if (th_audio_info(audio, &rate, NULL, &frames) != TH_STATUS_OK) frames = 0;
  pcm = (int16_t *)malloc(frames * sizeof *pcm + 1);
  if (frames == 0 || th_audio_samples_i16(audio, pcm, frames) != TH_STATUS_OK) {
    free(pcm);
    th_audio_free(audio);
    return -1;
  }
  write_wav(wav_path, pcm, frames, rate);
  seconds = (double)frames / rate;
  free(pcm);
  th_audio_free(audio);
  return seconds;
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
  size_t arg_len;
  char wav_path[4096];
  FILE *out;
  if (argc < 3) {
    fprintf(stderr, "usage: %s (LABELS.pho | \"text to say\") OUT.y4m [--no-render]\n", argv[0]);
    return 2;
  }
  if (th_head_new(TH_ABI_VERSION, NULL, &head) != TH_STATUS_OK) return fail("th_head_new");
  arg_len = strlen(argv[1]);
  if (arg_len > 4 && strcmp(argv[1] + arg_len - 4, ".pho") == 0) {
    n = read_pho(argv[1], phones, MAX_PHONES);
    if (n == 0) {
      fprintf(stderr, "dialogue: %s: no phones\n", argv[1]);
      return 1;
    }
    end = phones[n - 1].onset + phones[n - 1].duration;
  } else {
    snprintf(wav_path, sizeof wav_path, "%s.wav", argv[2]);
    end = speak(head, argv[1], wav_path); /* every event is in the head when this returns */
    if (end <= 0) return fail("th_head_speak");
    n = 0;
  }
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
    /* what is behind the clock can go */
    if (th_head_advance(head, t) != TH_STATUS_OK) return fail("th_head_advance");
  }
  fclose(out);
  free(rgba);
  free(planes);
  th_head_free(head);
  printf("dialogue: wrote %ld frames (%s)\n", frames, render ? "rendered" : "no rendering");
  return 0;
}
