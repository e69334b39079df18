/* nfq_delay: holds every packet of one NFQUEUE for a fixed delay, then accepts it (FIFO).
 * The test LAN (deploy/testlan.sh) runs one per host namespace on ingress:
 *   iptables -t mangle -A PREROUTING -i lan0 -j NFQUEUE --queue-num 0 --queue-bypass
 *   nfq_delay QUEUE DELAY_US
 * The kernel here has no netem. Ingress, not egress: held on OUTPUT, a packet stays charged to
 * its sending socket and TCP small queues cap throughput (about 1 MB/s at 5 ms).
 * Only metadata is copied to user space (the verdict needs the packet id alone). If this program
 * dies, --queue-bypass lets packets through unheld; a full queue fails open (no drops).
 * Build: cc -O2 -o nfq_delay nfq_delay.c -lnetfilter_queue -lnfnetlink */
#define _GNU_SOURCE
#include <errno.h>
#include <poll.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <arpa/inet.h>
#include <linux/netfilter.h>
#include <libnetfilter_queue/libnetfilter_queue.h>

#define RING (1u << 16) /* packets held at once; at most the kernel queue's length below */

static uint32_t ids[RING];
static int64_t due_ns[RING]; /* CLOCK_MONOTONIC, ns */
static unsigned head, count;
static int64_t delay_ns;
static volatile sig_atomic_t stop;

static int64_t now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (int64_t)t.tv_sec * 1000000000 + t.tv_nsec;
}

static int on_packet(struct nfq_q_handle *q, struct nfgenmsg *msg, struct nfq_data *d, void *unused) {
  (void)msg, (void)unused;
  struct nfqnl_msg_packet_hdr *h = nfq_get_msg_packet_hdr(d);
  if (!h) return 0;
  uint32_t id = ntohl(h->packet_id);
  if (count == RING) return nfq_set_verdict(q, id, NF_ACCEPT, 0, NULL); /* full: pass unheld */
  unsigned tail = (head + count) % RING;
  ids[tail] = id;
  due_ns[tail] = now_ns() + delay_ns;
  ++count;
  return 0;
}

static void on_signal(int sig) { (void)sig; stop = 1; }

int main(int argc, char **argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: nfq_delay QUEUE_NUM DELAY_US\n");
    return 2;
  }
  char *end = NULL;
  long queue = strtol(argv[1], &end, 10);
  if (*end || queue < 0 || queue > 65535) { fprintf(stderr, "nfq_delay: bad queue number %s\n", argv[1]); return 2; }
  long long us = strtoll(argv[2], &end, 10);
  if (*end || us < 0 || us > 10000000) { fprintf(stderr, "nfq_delay: delay %s: expected 0..10000000 us\n", argv[2]); return 2; }
  delay_ns = us * 1000;
  struct nfq_handle *h = nfq_open();
  if (!h) { perror("nfq_delay: nfq_open"); return 1; }
  struct nfq_q_handle *q = nfq_create_queue(h, (uint16_t)queue, on_packet, NULL);
  if (!q) { perror("nfq_delay: nfq_create_queue (queue taken?)"); return 1; }
  if (nfq_set_mode(q, NFQNL_COPY_META, 0) < 0) { perror("nfq_delay: nfq_set_mode"); return 1; }
  nfq_set_queue_maxlen(q, RING);
  nfq_set_queue_flags(q, NFQA_CFG_F_FAIL_OPEN, NFQA_CFG_F_FAIL_OPEN);
  nfnl_rcvbufsiz(nfq_nfnlh(h), 16 << 20);
  signal(SIGTERM, on_signal);
  signal(SIGINT, on_signal);
  int fd = nfq_fd(h);
  char buf[4096] __attribute__((aligned));
  while (!stop) {
    int64_t now = now_ns();
    while (count && due_ns[head] <= now) { /* release what is due, oldest first */
      nfq_set_verdict(q, ids[head], NF_ACCEPT, 0, NULL);
      head = (head + 1) % RING;
      --count;
    }
    /* Sleep until the next packet is due (ppoll: ns resolution, no busy wait). */
    struct timespec wait = {0, 0}, *timeout = NULL;
    if (count) {
      int64_t w = due_ns[head] - now;
      wait.tv_sec = w / 1000000000;
      wait.tv_nsec = w % 1000000000;
      timeout = &wait;
    }
    struct pollfd p = {fd, POLLIN, 0};
    int r = ppoll(&p, 1, timeout, NULL);
    if (r < 0 && errno != EINTR) { perror("nfq_delay: poll"); break; }
    if (r > 0) {
      for (;;) { /* drain every queued message without blocking */
        ssize_t n = recv(fd, buf, sizeof buf, MSG_DONTWAIT);
        if (n < 0) {
          if (errno == ENOBUFS) continue; /* the kernel dropped messages to us: go on */
          break;
        }
        nfq_handle_packet(h, buf, (int)n);
      }
    }
  }
  while (count) { /* accept what is still held before leaving */
    nfq_set_verdict(q, ids[head], NF_ACCEPT, 0, NULL);
    head = (head + 1) % RING;
    --count;
  }
  nfq_destroy_queue(q);
  nfq_close(h);
  return 0;
}
