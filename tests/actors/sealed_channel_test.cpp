// Sealed messages between nodes: authenticity, secrecy, freshness, rotation and key handling.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>

#include "actors/security/sealed_channel.hpp"
#include "run_ecove.hpp"

namespace fs = std::filesystem;
using namespace ecove::security;

namespace {

std::vector<std::uint8_t> bytes_of(std::string_view s) { return {s.begin(), s.end()}; }
std::string text_of(const std::vector<std::uint8_t>& b) { return {b.begin(), b.end()}; }

keyring ring_of(const cluster_key& k) { return keyring(cluster_key::from_text(k.to_text())); }

// Opens `msg` and requires it dropped for `reason`, counted once.
void require_dropped(opener& o, const std::vector<std::uint8_t>& msg, drop_reason reason) {
  const drop_counts before = o.drops();
  REQUIRE_FALSE(o.open(msg));
  REQUIRE(o.last_drop() == reason);
  REQUIRE(o.drops().of(reason) == before.of(reason) + 1);
  REQUIRE(o.drops().total() == before.total() + 1);
}

void require_what_lacks(const key_error& e, std::string_view secret) {
  INFO(e.what());
  REQUIRE(std::string(e.what()).find(secret) == std::string::npos);
}

} // namespace

TEST_CASE("sealed channel: round trip carries sender, incarnation, sequence and plaintext", "[security]") {
  const cluster_key k = cluster_key::generate();
  keyring tx_ring = ring_of(k), rx_ring = ring_of(k);
  sealer s(tx_ring, 7, 1234);
  opener o(rx_ring);
  for (std::uint64_t i = 0; i < 3; ++i) {
    const std::string text = "frame " + std::to_string(i) + " is ready";
    const auto msg = s.seal(bytes_of(text));
    REQUIRE(msg.size() == wire::min_bytes + text.size());
    REQUIRE(msg[0] == wire::magic);
    REQUIRE(msg[1] == wire::version);
    // Encrypted: the plaintext is not in the message.
    REQUIRE(std::search(msg.begin(), msg.end(), text.begin(), text.end()) == msg.end());
    const auto m = o.open(msg);
    REQUIRE(m);
    REQUIRE(m->sender == 7);
    REQUIRE(m->incarnation == 1234);
    REQUIRE(m->sequence == i);
    REQUIRE(m->key == k.id());
    REQUIRE(text_of(m->plaintext) == text);
  }
  // Empty messages too.
  const auto empty = o.open(s.seal({}));
  REQUIRE(empty);
  REQUIRE(empty->plaintext.empty());
  REQUIRE(o.accepted() == 4);
  REQUIRE(o.drops().total() == 0);
  REQUIRE_FALSE(o.last_drop());
}

TEST_CASE("sealed channel: the same plaintext seals differently each time (random nonce)", "[security]") {
  keyring ring(cluster_key::generate());
  sealer s(ring, 1, 1);
  const auto a = s.seal(bytes_of("same")), b = s.seal(bytes_of("same"));
  REQUIRE(std::vector(a.begin() + wire::nonce_at, a.begin() + wire::header_bytes) !=
          std::vector(b.begin() + wire::nonce_at, b.begin() + wire::header_bytes));
  REQUIRE(std::vector(a.begin() + wire::header_bytes, a.end()) != std::vector(b.begin() + wire::header_bytes, b.end()));
}

TEST_CASE("sealed channel: a node without the key can neither open nor inject", "[security]") {
  keyring ours(cluster_key::generate()), theirs(cluster_key::generate());
  REQUIRE(ours.primary().id() != theirs.primary().id());
  sealer outsider(theirs, 9, 1);
  opener o(ours);
  // Sealed with another key: its id is unknown here.
  require_dropped(o, outsider.seal(bytes_of("let me in")), drop_reason::unknown_key);

  // An outsider copying our key id into its header still fails authentication.
  auto forged = outsider.seal(bytes_of("let me in"));
  std::copy(ours.primary().id().bytes.begin(), ours.primary().id().bytes.end(), forged.begin() + wire::key_id_at);
  require_dropped(o, forged, drop_reason::forged_or_tampered);

  // So does a well-formed header over random ciphertext.
  sealer insider(ours, 9, 1);
  auto random_body = insider.seal(bytes_of("genuine"));
  for (std::size_t i = wire::header_bytes; i < random_body.size(); ++i) random_body[i] = static_cast<std::uint8_t>(i * 37);
  require_dropped(o, random_body, drop_reason::forged_or_tampered);

  // And the outsider's opener cannot read ours.
  opener eavesdropper(theirs);
  require_dropped(eavesdropper, insider.seal(bytes_of("secret")), drop_reason::unknown_key);
  REQUIRE(o.accepted() == 0);
  REQUIRE(eavesdropper.accepted() == 0);
}

TEST_CASE("sealed channel: every single-bit flip, header or body, is rejected", "[security]") {
  keyring ring(cluster_key::generate());
  sealer s(ring, 3, 42);
  opener o(ring);
  const auto msg = s.seal(bytes_of("twenty bytes of data"));
  std::size_t flips = 0;
  for (std::size_t i = 0; i < msg.size(); ++i)
    for (int b = 0; b < 8; ++b) {
      auto bad = msg;
      bad[i] ^= static_cast<std::uint8_t>(1u << b);
      INFO("byte " << i << " bit " << b);
      REQUIRE_FALSE(o.open(bad));
      const drop_reason why = *o.last_drop();
      if (i < wire::key_id_at) REQUIRE(why == drop_reason::bad_version);
      else if (i < wire::sender_at) REQUIRE(why == drop_reason::unknown_key);
      else REQUIRE(why == drop_reason::forged_or_tampered);
      ++flips;
    }
  REQUIRE(o.drops().total() == flips);
  REQUIRE(o.drops().forged_or_tampered == (msg.size() - wire::sender_at) * 8);
  // Nothing rejected above moved the opener's state: the untouched message still opens.
  REQUIRE(o.open(msg));
}

TEST_CASE("sealed channel: every truncation is rejected", "[security]") {
  keyring ring(cluster_key::generate());
  sealer s(ring, 3, 42);
  opener o(ring);
  const auto msg = s.seal(bytes_of("some plaintext"));
  for (std::size_t n = 0; n < msg.size(); ++n) {
    INFO("length " << n);
    const std::vector<std::uint8_t> cut(msg.begin(), msg.begin() + static_cast<std::ptrdiff_t>(n));
    REQUIRE_FALSE(o.open(cut));
    REQUIRE(o.last_drop() == (n < wire::min_bytes ? drop_reason::truncated : drop_reason::forged_or_tampered));
  }
  REQUIRE(o.drops().truncated == wire::min_bytes);
  REQUIRE(o.drops().forged_or_tampered == msg.size() - wire::min_bytes);
  REQUIRE(o.open(msg));
}

TEST_CASE("sealed channel: replays are dropped, reordering within the window is accepted once", "[security]") {
  keyring ring(cluster_key::generate());
  sealer s(ring, 5, 1);
  opener o(ring);
  std::vector<std::vector<std::uint8_t>> msgs;
  for (int i = 0; i < 5; ++i) msgs.push_back(s.seal(bytes_of(std::string("m").append(std::to_string(i)))));

  SECTION("exact copy") {
    REQUIRE(o.open(msgs[0]));
    require_dropped(o, msgs[0], drop_reason::replayed);
    REQUIRE(o.open(msgs[1]));
    require_dropped(o, msgs[1], drop_reason::replayed);
    require_dropped(o, msgs[0], drop_reason::replayed);
  }
  SECTION("out of order") {
    for (int i : {0, 3, 1, 4, 2}) {
      const auto m = o.open(msgs[static_cast<std::size_t>(i)]);
      REQUIRE(m);
      REQUIRE(m->sequence == static_cast<std::uint64_t>(i));
    }
    for (const auto& m : msgs) require_dropped(o, m, drop_reason::replayed);
    REQUIRE(o.accepted() == 5);
  }
}

TEST_CASE("sealed channel: the replay window's edges", "[security]") {
  keyring ring(cluster_key::generate());
  sealer s(ring, 5, 1);
  opener o(ring);
  std::vector<std::vector<std::uint8_t>> msgs;
  for (std::uint64_t i = 0; i < opener::window + 100; ++i) msgs.push_back(s.seal(bytes_of("x")));
  const std::uint64_t last = msgs.size() - 1;
  REQUIRE(o.open(msgs[last]));
  // last - window is just below the window; last - window + 1 its oldest slot.
  require_dropped(o, msgs[last - opener::window], drop_reason::replayed);
  require_dropped(o, msgs[0], drop_reason::replayed);
  REQUIRE(o.open(msgs[last - opener::window + 1]));
  require_dropped(o, msgs[last - opener::window + 1], drop_reason::replayed);
  REQUIRE(o.open(msgs[last - 1]));

  // A slide of less than a window clears exactly the slots it passes over.
  opener p(ring);
  for (std::uint64_t i = 0; i <= 60; ++i) REQUIRE(p.open(msgs[i]));
  REQUIRE(p.open(msgs[opener::window + 50]));           // slides over slots 61 .. 1023 and 0 .. 50
  REQUIRE(p.open(msgs[opener::window + 49]));           // slot 49, marked by msgs[49], was cleared
  require_dropped(p, msgs[opener::window + 49], drop_reason::replayed);
  require_dropped(p, msgs[50], drop_reason::replayed);  // just below the window now
  require_dropped(p, msgs[51], drop_reason::replayed);  // in the window, seen, slot not cleared
  REQUIRE(p.open(msgs[64])); // in the window, never seen

  // A jump of a window or more forgets every slot.
  opener q(ring);
  for (std::uint64_t i = 0; i <= 10; ++i) REQUIRE(q.open(msgs[i]));
  REQUIRE(q.open(msgs[opener::window + 20]));
  REQUIRE(q.open(msgs[opener::window + 5])); // slot 5, marked by msgs[5]
  require_dropped(q, msgs[10], drop_reason::replayed);
}

TEST_CASE("sealed channel: incarnations: stale ones dropped, a restarted sender accepted", "[security]") {
  keyring ring(cluster_key::generate());
  opener o(ring);
  sealer old_life(ring, 11, 100);
  for (int i = 0; i < 10; ++i) REQUIRE(o.open(old_life.seal(bytes_of("before"))));
  // The node restarts: higher incarnation, sequence from 0 again.
  sealer new_life(ring, 11, 101);
  const auto first = o.open(new_life.seal(bytes_of("after")));
  REQUIRE(first);
  REQUIRE(first->incarnation == 101);
  REQUIRE(first->sequence == 0);
  REQUIRE(o.open(new_life.seal(bytes_of("after"))));
  // Anything from the previous life, new or replayed, is stale now.
  require_dropped(o, old_life.seal(bytes_of("zombie")), drop_reason::stale_incarnation);
  // Another sender with the same sequence numbers is independent.
  sealer other(ring, 12, 5);
  REQUIRE(o.open(other.seal(bytes_of("hello"))));
  REQUIRE(o.accepted() == 13);
}

TEST_CASE("sealed channel: key rotation", "[security]") {
  const cluster_key k1 = cluster_key::generate(), k2 = cluster_key::generate();
  keyring old_node = ring_of(k1);     // not yet rolled out
  keyring rolled_out = ring_of(k2);   // new primary, old key accepted
  rolled_out.accept(cluster_key::from_text(k1.to_text()));
  REQUIRE(rolled_out.accepted() == std::vector{k1.id()});

  sealer from_old(old_node, 1, 1), from_new(rolled_out, 2, 1);
  opener at_new(rolled_out), at_old(old_node);
  const auto m1 = at_new.open(from_old.seal(bytes_of("old key")));
  REQUIRE(m1);
  REQUIRE(m1->key == k1.id());
  const auto sealed_new = from_new.seal(bytes_of("new key"));
  REQUIRE(std::equal(k2.id().bytes.begin(), k2.id().bytes.end(), sealed_new.begin() + wire::key_id_at));
  REQUIRE(at_new.open(sealed_new)->key == k2.id());
  require_dropped(at_old, sealed_new, drop_reason::unknown_key); // why the old key must go second

  // The rollout finished: the old key is removed and no longer opens.
  REQUIRE(rolled_out.remove(k1.id()));
  REQUIRE_FALSE(rolled_out.remove(k1.id()));
  require_dropped(at_new, from_old.seal(bytes_of("old key")), drop_reason::unknown_key);
  REQUIRE_THROWS_AS(rolled_out.remove(k2.id()), key_error);

  // rotate(): the previous primary stays accepted; the sealer seals with the new one at once.
  keyring r = ring_of(k1);
  sealer s(r, 3, 1);
  REQUIRE(opener(r).open(s.seal(bytes_of("a")))->key == k1.id());
  r.rotate(cluster_key::from_text(k2.to_text()));
  REQUIRE(r.primary().id() == k2.id());
  REQUIRE(r.accepted() == std::vector{k1.id()});
  opener o(r);
  REQUIRE(o.open(s.seal(bytes_of("b")))->key == k2.id());
  REQUIRE(o.open(sealer(old_node, 4, 1).seal(bytes_of("c")))->key == k1.id());
}

TEST_CASE("sealed channel: keyring limits", "[security]") {
  const cluster_key k = cluster_key::generate();
  keyring r = ring_of(k);
  REQUIRE_THROWS_AS(r.accept(cluster_key::from_text(k.to_text())), key_error); // the primary again
  for (std::size_t i = 0; i < keyring::max_accepted; ++i) r.accept(cluster_key::generate());
  REQUIRE(r.accepted().size() == keyring::max_accepted);
  REQUIRE_THROWS_AS(r.accept(cluster_key::generate()), key_error);
  REQUIRE_THROWS_AS(r.rotate(cluster_key::generate()), key_error);
  REQUIRE(r.primary().id() == k.id());
  REQUIRE(r.find(k.id()) == &r.primary());
  REQUIRE_FALSE(r.find(cluster_key::generate().id()));
}

TEST_CASE("sealed channel: key text round trip, ids and moves", "[security]") {
  const cluster_key k = cluster_key::generate();
  const std::string text = k.to_text();
  REQUIRE(text.starts_with(cluster_key::text_prefix));
  REQUIRE(text.size() == cluster_key::text_prefix.size() + 44);
  const cluster_key back = cluster_key::from_text("  " + text + "\n");
  REQUIRE(back.id() == k.id());
  REQUIRE(back.to_text() == text);
  REQUIRE(std::equal(k.secret(), k.secret() + cluster_key::size, back.secret()));
  REQUIRE(cluster_key::generate().id() != k.id());
  REQUIRE(k.id().hex().size() == 16);
  REQUIRE(text.find(k.id().hex()) == std::string::npos);

  // The same 32 bytes as the shell route writes them (base64 of bytes 0..31) give a stable id.
  const cluster_key fixed = cluster_key::from_text("ecove-key-v1:AAECAwQFBgcICQoLDA0ODxAREhMUFRYXGBkaGxwdHh8=");
  for (std::size_t i = 0; i < cluster_key::size; ++i) REQUIRE(fixed.secret()[i] == i);
  REQUIRE(fixed.id() == cluster_key::from_text(fixed.to_text()).id());

  cluster_key moved = cluster_key::from_text(text);
  cluster_key to(std::move(moved));
  REQUIRE(to.id() == k.id());
  REQUIRE_THROWS_AS(moved.secret(), key_error); // NOLINT(bugprone-use-after-move): deliberately
  REQUIRE_THROWS_AS(keyring(std::move(moved)), key_error);
}

TEST_CASE("sealed channel: key text errors never echo the key", "[security]") {
  const std::string b64 = cluster_key::generate().to_text().substr(cluster_key::text_prefix.size());
  for (const std::string& bad : {"ecove-kee-v1:" + b64, b64, "ecove-key-v2:" + b64}) {
    try {
      (void)cluster_key::from_text(bad);
      FAIL("accepted " << bad.substr(0, 12));
    } catch (const key_error& e) {
      REQUIRE(std::string(e.what()).find("does not start with") != std::string::npos);
      require_what_lacks(e, b64);
      require_what_lacks(e, b64.substr(0, 8));
    }
  }
  const std::string too_long = b64 + "AAAA", too_short = b64.substr(0, 40), not_b64 = b64.substr(0, 43) + "!",
                    decodes_short = std::string(42, 'Q') + "==";
  for (const std::string& bad : {too_long, too_short, not_b64, decodes_short}) {
    try {
      (void)cluster_key::from_text(std::string(cluster_key::text_prefix) + bad);
      FAIL("accepted a malformed key");
    } catch (const key_error& e) {
      require_what_lacks(e, bad);
      require_what_lacks(e, bad.substr(0, 8));
    }
  }
  REQUIRE_THROWS_WITH(cluster_key::from_text(std::string(cluster_key::text_prefix) + too_short),
                      Catch::Contains("40 characters") && Catch::Contains("expected 44"));
  REQUIRE_THROWS_WITH(cluster_key::from_text(std::string(cluster_key::text_prefix) + decodes_short),
                      Catch::Contains("decodes to 31 bytes"));
  REQUIRE_THROWS_WITH(cluster_key::from_text(std::string(cluster_key::text_prefix) + not_b64),
                      Catch::Contains("not valid base64"));
}

TEST_CASE("sealed channel: key files", "[security]") {
  const fs::path dir = ecove::testing::temp_dir();
  const cluster_key k = cluster_key::generate();
  const std::string b64 = k.to_text().substr(cluster_key::text_prefix.size());
  const auto write = [&](const std::string& name, const std::string& content) {
    std::ofstream(dir / name, std::ios::binary) << content;
    fs::permissions(dir / name, fs::perms::owner_read | fs::perms::owner_write);
    return dir / name;
  };

  REQUIRE(cluster_key::from_file(write("good.key", k.to_text() + "\n")).id() == k.id());
  // Readable by anyone but the owner: refused by name, with the fix, as ssh does.
  const fs::path open_key = write("open.key", k.to_text() + "\n");
  for (const auto mode : {fs::perms::owner_read | fs::perms::group_read, fs::perms::owner_read | fs::perms::others_read,
                          fs::perms::owner_all | fs::perms::group_all | fs::perms::others_all}) {
    fs::permissions(open_key, mode);
    REQUIRE_THROWS_WITH(cluster_key::from_file(open_key), Catch::Contains(open_key.string()) &&
                                                              Catch::Contains("too open") && Catch::Contains("chmod 600"));
  }
  fs::permissions(open_key, fs::perms::owner_read); // 0400 is fine
  REQUIRE(cluster_key::from_file(open_key).id() == k.id());

  const fs::path missing = dir / "missing.key";
  REQUIRE_THROWS_WITH(cluster_key::from_file(missing),
                      Catch::Contains(missing.string()) && Catch::Contains("does not exist"));
  REQUIRE_THROWS_WITH(cluster_key::from_file(dir), Catch::Contains("not a regular file"));
  REQUIRE_THROWS_WITH(cluster_key::from_file(write("big.key", std::string(5000, 'A'))),
                      Catch::Contains("more than"));

  for (const std::string& content : {"ecove-kee-v1:" + b64 + "\n", "ecove-key-v1:" + b64.substr(0, 30) + "\n", b64}) {
    const fs::path f = write("bad.key", content);
    try {
      (void)cluster_key::from_file(f);
      FAIL("accepted a malformed key file");
    } catch (const key_error& e) {
      REQUIRE(std::string(e.what()).find(f.string()) != std::string::npos);
      require_what_lacks(e, b64.substr(0, 30));
      require_what_lacks(e, b64.substr(0, 8));
    }
  }
  fs::remove_all(dir);
}
