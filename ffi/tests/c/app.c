/* The program of docs/c-api.md: build it with
 *   cc app.c $(pkg-config --cflags --libs talkinghead) */
#include <stdio.h>
#include <talkinghead.h>

int main(void) {
  th_head *head = NULL;
  float y[64];
  size_t n = 0;
  char name[64], err[256];
  if (th_head_new(TH_ABI_VERSION, NULL, &head) != TH_STATUS_OK ||
      th_head_push_phoneme(head, "a", 1, 0.0, 0.2) != TH_STATUS_OK || /* IPA, onset s, duration s */
      th_head_parameter_count(head, &n) != TH_STATUS_OK || n > 64 ||
      th_head_eval_params(head, 0.1, y, n) != TH_STATUS_OK ||
      th_head_parameter_info(head, 0, name, sizeof name, NULL, NULL, NULL) != TH_STATUS_OK) {
    if (th_last_error_message(err, sizeof err, NULL) != TH_STATUS_OK) err[0] = '\0';
    fprintf(stderr, "talkinghead: %s\n", err);
    th_head_free(head);
    return 1;
  }
  printf("%s %s = %.3f at t = 0.1 s\n", th_version(), name, y[0]);
  th_head_free(head);
  return 0;
}
