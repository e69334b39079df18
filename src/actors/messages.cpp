#include "actors/messages.hpp"
#include "actors/actors.hpp"

#include <chrono>

namespace ecove::actors {

void register_messages(caf::actor_system_config& cfg) {
  cfg.add_message_type<face_block>("ecove::face_block");
  cfg.add_message_type<mask_block>("ecove::mask_block");
  cfg.add_message_type<render_settings>("ecove::render_settings");
  cfg.add_message_type<scene_part>("ecove::scene_part");
  cfg.add_message_type<buddy_set>("ecove::buddy_set");
  cfg.add_message_type<ring_update>("ecove::ring_update");
  cfg.add_message_type<memory_report>("ecove::memory_report");
  cfg.add_message_type<viewpoint>("ecove::viewpoint");
  cfg.add_message_type<frame_token>("ecove::frame_token");
  cfg.add_message_type<send_turn>("ecove::send_turn");
  cfg.add_message_type<sub_image>("ecove::sub_image");
  cfg.add_message_type<frame_plan>("ecove::frame_plan");
  cfg.add_message_type<join_request>("ecove::join_request");
  cfg.add_message_type<join_refused>("ecove::join_refused");
  cfg.add_message_type<stop_request>("ecove::stop_request");
  cfg.add_message_type<node_ready>("ecove::node_ready");
  cfg.add_message_type<frame_done>("ecove::frame_done");
  cfg.add_message_type<cluster_failure>("ecove::cluster_failure");
  cfg.add_message_type<buddy_down>("ecove::buddy_down");
  cfg.add_message_type<owner_set_version>("ecove::owner_set_version");
  cfg.add_message_type<buddy_set_request>("ecove::buddy_set_request");
  cfg.add_message_type<gossip_event>("ecove::gossip_event");
  cfg.add_message_type<bulk_chunk>("ecove::bulk_chunk");
  cfg.add_message_type<bulk_ack>("ecove::bulk_ack");
  cfg.add_message_type<view_spec>("ecove::view_spec");
  cfg.add_message_type<viewer_input>("ecove::viewer_input");
  cfg.add_message_type<ring_event>("ecove::ring_event");
  cfg.add_message_type<stage_progress>("ecove::stage_progress");
  cfg.add_message_type<ds_replica>("ecove::ds_replica");
  cfg.add_message_type<standby_of>("ecove::standby_of");
  cfg.add_message_type<mesh_request>("ecove::mesh_request");
  cfg.add_message_type<mesh_file>("ecove::mesh_file");
}

std::string describe(const std::exception_ptr& e) {
  try {
    if (e) std::rethrow_exception(e);
  } catch (const std::exception& x) {
    return x.what();
  } catch (...) {
  }
  return "an unknown exception";
}

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::int64_t wall_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

} // namespace ecove::actors
