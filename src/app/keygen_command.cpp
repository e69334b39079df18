#include "app/keygen_command.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <iostream>

#include "actors/security/sealed_channel.hpp"

namespace ecove::app {

keygen_command::keygen_command(CLI::App& parent) {
  cmd_ = parent.add_subcommand("keygen", "Make a new cluster key (ecove-key-v1:BASE64) and print its public id");
  cmd_->add_option("--out,-o", out_, "Write the key to this new file (mode 600) instead of standard output");
}

int keygen_command::run() const {
  try {
    const auto key = security::cluster_key::generate();
    const std::string text = key.to_text() + "\n";
    if (out_.empty()) {
      std::cout << text;
    } else {
      // O_EXCL: never overwrite a key; 0600: readable by the owner only.
      const int fd = ::open(out_.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0600);
      if (fd < 0) throw std::runtime_error(out_ + ": cannot create the key file: " + std::strerror(errno));
      const bool ok = ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size());
      if (::close(fd) != 0 || !ok) throw std::runtime_error(out_ + ": cannot write the key file");
    }
    std::cerr << "key id " << key.id().hex() << (out_.empty() ? "" : " written to " + out_) << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "ecove keygen: error: " << e.what() << "\n";
    return 1;
  }
}

} // namespace ecove::app
