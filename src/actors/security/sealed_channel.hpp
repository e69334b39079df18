#pragma once
/// Authenticated encryption of every message between cluster nodes (issue 7), CAF-free. A node
/// seals with the cluster key from its config; a node without the key can neither read a sealed
/// message nor make one that another node accepts. docs/security.md has the threat model.
///
/// Wire format of a sealed message (integers little-endian; header = 58 bytes):
///
///   offset size  field
///        0    1  magic 0xEC
///        1    1  version 0x01
///        2    8  key id of the key that sealed it (cluster_key::id)
///       10    8  sender node id
///       18    8  sender incarnation (strictly greater on each start of the sender's process)
///       26    8  sequence number (0, 1, 2, ... per sender incarnation)
///       34   24  nonce (random)
///       58    n  ciphertext of the n-byte plaintext, XChaCha20-Poly1305-IETF
///     58+n   16  Poly1305 tag
///
/// The whole 58-byte header is the AEAD's associated data, so every header bit is authenticated:
/// a message is at least 74 bytes. The nonce is 24 random bytes (randombytes_buf), not derived
/// from (sender, incarnation, sequence): uniqueness then never depends on incarnations being
/// distinct across restarts or on node ids being distinct, and with 192 bits random nonces do
/// not collide (2^-96 after 2^48 messages under one key).
///
/// The header does not name the recipient: anyone on the network may hand a message meant for
/// one node to another (each accepts it once); messages for one node must name it inside.

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace ecove::security {

/// A bad key, key text, key file or keyring operation. The message names the file and what is
/// wrong; it never contains key bytes or key text.
class key_error : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// Names a key in headers and logs: the first 8 bytes of the 16-byte BLAKE2b of the message
/// "ecove-key-id-v1" keyed with the key. Not secret (a keyed hash reveals nothing of its key).
struct key_id {
  std::array<std::uint8_t, 8> bytes{};
  std::string hex() const; ///< 16 lowercase hex digits
  auto operator<=>(const key_id&) const = default;
};

/// The 32-byte cluster key, in sodium_malloc'd memory (guard pages, mlock'ed where the limit
/// allows, read-only once filled; zeroed on destruction). Movable, not copyable, not printable.
///
/// Text form: "ecove-key-v1:" followed by the standard base64 (with padding, 44 characters) of
/// the 32 bytes, e.g. `echo "ecove-key-v1:$(head -c 32 /dev/urandom | base64)"`.
class cluster_key {
public:
  static constexpr std::size_t size = 32;
  static constexpr std::string_view text_prefix = "ecove-key-v1:";

  /// 32 bytes from libsodium's CSPRNG.
  static cluster_key generate();
  /// The text form; whitespace around it is ignored. Throws key_error.
  static cluster_key from_text(std::string_view text);
  /// A file holding the text form (at most 4 KiB). Throws key_error naming the file.
  static cluster_key from_file(const std::filesystem::path& file);

  cluster_key(cluster_key&& other) noexcept;
  cluster_key& operator=(cluster_key&& other) noexcept;
  cluster_key(const cluster_key&) = delete;
  cluster_key& operator=(const cluster_key&) = delete;
  ~cluster_key();

  /// The text form (for `ecove keygen`): the returned string is ordinary memory, secret.
  std::string to_text() const;
  const key_id& id() const { return id_; }
  /// The raw 32 bytes, for the AEAD calls. Throws key_error on a moved-from key.
  const std::uint8_t* secret() const;

private:
  cluster_key(); // allocates; filled by the factories, then finish()
  void finish(); // makes the bytes read-only and computes the id
  std::uint8_t* bytes_ = nullptr;
  key_id id_;
};

/// The keys a node uses: the primary seals; the primary and up to max_accepted older keys open
/// (looked up by the key id in the header). Rotation: docs/security.md.
class keyring {
public:
  static constexpr std::size_t max_accepted = 3;

  explicit keyring(cluster_key primary);

  /// Opens messages sealed with `key` too. Throws key_error when its id is already in the ring
  /// or max_accepted keys are already accepted.
  void accept(cluster_key key);
  /// `key` becomes the primary; the previous primary stays accepted (same limits as accept).
  void rotate(cluster_key key);
  /// Stops accepting a non-primary key; false when no such key is accepted. Throws key_error
  /// for the primary's id.
  bool remove(const key_id& id);

  const cluster_key& primary() const { return primary_; }
  /// The primary or an accepted key with this id; nullptr otherwise.
  const cluster_key* find(const key_id& id) const;
  /// Ids of the accepted (non-primary) keys, in the order they were added.
  std::vector<key_id> accepted() const;

private:
  cluster_key primary_;
  std::vector<cluster_key> accepted_;
};

/// The layout above, for tests and for callers that size buffers.
namespace wire {
inline constexpr std::uint8_t magic = 0xEC, version = 0x01;
inline constexpr std::size_t key_id_at = 2, sender_at = 10, incarnation_at = 18, sequence_at = 26,
                             nonce_at = 34, header_bytes = 58, tag_bytes = 16,
                             min_bytes = header_bytes + tag_bytes;
} // namespace wire

/// Seals one sender's messages. Holds a reference to the keyring (which must outlive it) and
/// seals with its current primary, so a rotation takes effect on the next message. Not
/// thread-safe: one sealer per sending actor.
class sealer {
public:
  /// `incarnation` must be strictly greater on each start of this node (e.g. wall-clock ns at
  /// start): receivers drop any message from a lower incarnation than one they have opened.
  sealer(const keyring& keys, std::uint64_t self_id, std::uint64_t incarnation);
  /// Seals with `key` whatever the primary (it must outlive the sealer): a sealed tunnel answers
  /// with the key its peer used, so a peer not yet given a rotated key still connects.
  sealer(const cluster_key& key, std::uint64_t self_id, std::uint64_t incarnation);

  /// plaintext.size() + wire::min_bytes bytes; sequence numbers 0, 1, 2, ...
  std::vector<std::uint8_t> seal(std::span<const std::uint8_t> plaintext);

  std::uint64_t next_sequence() const { return next_; }

private:
  const keyring* keys_ = nullptr;
  const cluster_key* pinned_ = nullptr;
  std::uint64_t self_, incarnation_, next_ = 0;
};

struct opened {
  std::uint64_t sender = 0, incarnation = 0, sequence = 0;
  key_id key; ///< that sealed it: lets a rotation see who still seals with the old key
  std::vector<std::uint8_t> plaintext;
};

enum class drop_reason { truncated, bad_version, unknown_key, forged_or_tampered, replayed, stale_incarnation };
const char* to_string(drop_reason r);

/// Messages dropped by an opener, per reason. The checks run in this order, and replayed and
/// stale_incarnation are decided only after authentication, so they count genuine messages seen
/// again (an attacker's inventions count as forged_or_tampered, or earlier reasons).
struct drop_counts {
  std::uint64_t truncated = 0;          ///< shorter than wire::min_bytes
  std::uint64_t bad_version = 0;        ///< magic or version byte not ours
  std::uint64_t unknown_key = 0;        ///< key id neither the primary nor accepted
  std::uint64_t forged_or_tampered = 0; ///< AEAD check failed (wrong key, any changed bit, cut short)
  std::uint64_t replayed = 0;           ///< sequence already opened, or older than the window
  std::uint64_t stale_incarnation = 0;  ///< lower incarnation than one already opened from that sender
  std::uint64_t total() const;
  std::uint64_t of(drop_reason r) const;
  drop_counts& operator+=(const drop_counts& o);
};

/// Every drop_reason, in the order of the checks.
inline constexpr drop_reason all_drop_reasons[] = {
    drop_reason::truncated, drop_reason::bad_version, drop_reason::unknown_key,
    drop_reason::forged_or_tampered, drop_reason::replayed, drop_reason::stale_incarnation};

/// Opens the messages of all senders and drops the rest. Per sender it keeps the highest
/// incarnation opened and, for it, a sliding window over the last `window` sequence numbers
/// below the highest opened: a sequence above the highest is accepted and slides the window; one
/// inside the window is accepted once, in any order (reordering is normal with several
/// connections); one below the window is dropped as replayed. A higher incarnation (the sender
/// restarted) starts a fresh window, so its sequence may restart at 0. State changes only on
/// authenticated messages. A restarted receiver starts empty: docs/security.md says what that
/// allows. Holds a reference to the keyring (which must outlive it). Not thread-safe.
class opener {
public:
  static constexpr std::uint64_t window = 1024; ///< sequence numbers

  explicit opener(const keyring& keys);

  /// The message when it passes every check; nullopt (counted in drops()) otherwise.
  std::optional<opened> open(std::span<const std::uint8_t> bytes);

  const drop_counts& drops() const { return drops_; }
  /// Why the latest open() dropped its message; nullopt when it was accepted (or none yet).
  std::optional<drop_reason> last_drop() const { return last_drop_; }
  std::uint64_t accepted() const { return accepted_; }

private:
  struct sender_state {
    std::uint64_t incarnation = 0;
    std::uint64_t highest = 0;                      ///< highest sequence opened in this incarnation
    std::array<std::uint64_t, window / 64> seen{}; ///< bit (s % window) for s in (highest - window, highest]
  };
  std::optional<opened> drop(drop_reason r);
  const keyring* keys_;
  std::map<std::uint64_t, sender_state> senders_;
  drop_counts drops_;
  std::optional<drop_reason> last_drop_;
  std::uint64_t accepted_ = 0;
};

} // namespace ecove::security
