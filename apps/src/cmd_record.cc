// omni record --config record.yaml --out FLIGHT.mcap [--duration S]; omni devices
#include <signal.h>

#include <filesystem>
#include <iostream>
#include <memory>

#include "args.h"
#include "command_table.h"
#include "commands.h"
#include "omni/core/logging.h"
#include "omni/core/options_schema.h"
#include "omni/recorder/record_writer.h"
#include "omni/recorder/recorder.h"
#include "omni/viewer/protocol.h"
#include "omni/viewer/rig_stream.h"
#include "signals.h"

namespace omni::apps {

namespace {

// omni devices: what the recorder can use.
void RegisterDevicesCommand(CLI::App& app) {
  CLI::App* dev = app.add_subcommand("devices", std::string(CommandSummary("devices")));
  dev->callback([=] {
    const auto cams = recorder::ListVideoDevices();
    std::cout << "V4L2 devices:" << (cams.empty() ? " none" : "") << "\n";
    for (const auto& c : cams) {
      if (!c.error.empty()) {
        std::cout << "  " << c.path << ": " << c.error << "\n";
        continue;
      }
      std::cout << "  " << c.path << ": '" << c.card << "' (" << c.driver << ", " << c.bus << ")" << (c.capture ? "" : " not a capture device") << "\n";
      for (const auto& f : c.formats) std::cout << "    " << f << "\n";
    }
    const auto chips = recorder::ListGpioChips();
    std::cout << "GPIO chips:" << (chips.empty() ? " none" : "") << "\n";
    for (const auto& c : chips) {
      std::cout << "  " << c.path << " '" << c.label << "' " << c.lines.size() << " lines\n";
      for (const auto& l : c.lines) std::cout << "    " << l << "\n";
    }
    const auto ports = recorder::ListSerialPorts();
    std::cout << "Serial ports:" << (ports.empty() ? " none" : "") << "\n";
    for (const auto& p : ports) std::cout << "  " << p << "\n";
  });
}

// --view: the recording streamed to Foxglove (previews, IMU, diagnostics) beside the file.
Result<std::shared_ptr<viewer::RigStream>> StartView(const std::string& spec, double preview_hz, int preview_width, const Rig& rig, recorder::RecordRun* run) {
  OMNI_ASSIGN_OR_RETURN(const auto addr, viewer::ParseViewAddress(spec));
  viewer::StreamOptions so;
  so.server.address = addr.first, so.server.port = addr.second, so.server.name = "omni record";
  so.preview_hz = preview_hz, so.preview_width = preview_width;
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<viewer::RigStream> started, viewer::RigStream::Start(rig, so));
  std::shared_ptr<viewer::RigStream> view = std::move(started);
  LogInfo("view: {} (Foxglove: Open connection -> Foxglove WebSocket)", view->url());
  run->on_frame_set = [view](std::shared_ptr<const formats::FrameSet> fs) { view->FrameSet(std::move(fs)); };
  run->on_imu = [view](const formats::ImuSample& s) { view->Imu(s); };
  return view;
}

}  // namespace

void RegisterRecordCommands(CLI::App& app, int* exit_code) {
  struct Args {
    std::string config, out, view;
    double preview_hz = 4;
    int preview_width = 320;
    double duration_s = 0;
    bool dump_config = false, dump_markdown = false, force = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("record", std::string(CommandSummary("record")));
  cmd->add_option("--config", a->config, "recorder YAML (hw/omninxt/record.yaml; every field: --dump-config)");
  cmd->add_option("--out", a->out, "log to write (FLIGHT.mcap; splits FLIGHT_001.mcap, ...)");
  cmd->add_option("--duration", a->duration_s, "stop after S seconds (default: until Ctrl-C / SIGTERM)")->check(CLI::NonNegativeNumber);
  cmd->add_flag("--force", a->force, "overwrite an existing --out");
  cmd->add_option("--view", a->view,
                  "[ADDR:]PORT: a Foxglove WebSocket view while recording (camera previews, IMU, diagnostics; 127.0.0.1 unless an address is given)");
  cmd->add_option("--view-preview-hz", a->preview_hz, "--view: camera previews per second")->capture_default_str();
  cmd->add_option("--view-preview-width", a->preview_width, "--view: preview width in pixels")->capture_default_str();
  cmd->add_flag("--dump-config", a->dump_config, "print every option with its default and exit");
  AddDumpConfigMarkdown(cmd, &a->dump_markdown);
  cmd->footer(
      "While recording the file is FLIGHT.mcap.partial; it becomes FLIGHT.mcap when closed. After a crash,\n"
      "`omni recover FLIGHT.mcap.partial --out FLIGHT.mcap` saves everything but the last open chunk (<= writer.chunk_s).\n"
      "Exit code: 0 recorded, 2 stopped early (disk watchdog, write or device failure; the file is valid), 1 failure.");
  cmd->callback([=] {
    auto fail = [&](const Status& s) {
      LogError("{}", s.message());
      *exit_code = 1;
    };
    recorder::RecordOptions o;
    if (a->dump_markdown) {
      std::cout << DumpOptionsMarkdown(o);
      return;
    }
    if (!a->config.empty()) {
      Result<recorder::RecordOptions> r = recorder::LoadRecordOptions(a->config);
      if (!r.ok()) return fail(r.status());
      o = *r;
    }
    if (a->dump_config) {
      std::cout << "# omni record configuration (" << (a->config.empty() ? "defaults" : a->config) << ")\n" << DumpOptionsYaml(o);
      return;
    }
    if (a->out.empty()) return fail(InvalidArgumentError("omni record: --out FLIGHT.mcap is required"));
    if (!a->force && (std::filesystem::exists(a->out) || std::filesystem::exists(a->out + ".partial"))) {
      return fail(InvalidArgumentError(a->out + ": exists already (a recording is never overwritten without --force)"));
    }
    Result<Rig> rig = recorder::LoadRecordRig(o);
    if (!rig.ok()) return fail(rig.status());
    Result<recorder::RecordSources> sources = recorder::OpenRecordSources(o);
    if (!sources.ok()) return fail(sources.status());
    recorder::KeepFreedMemory();
    CatchStopSignals();
    signal(SIGPIPE, SIG_IGN);
    signal(SIGXFSZ, SIG_IGN);  // A file-size limit fails the write (EFBIG) instead of killing us.
    recorder::RecordRun run;
    run.out = a->out;
    run.duration_s = a->duration_s;
    run.stop = &StopRequested();
    // Each status also as /diagnostics: into the recording, and to the view.
    auto writer = std::make_shared<std::atomic<recorder::RecordWriter*>>(nullptr);
    run.on_writer = [writer](recorder::RecordWriter* w) { *writer = w; };
    std::shared_ptr<viewer::RigStream> view;
    if (!a->view.empty()) {
      Result<std::shared_ptr<viewer::RigStream>> started = StartView(a->view, a->preview_hz, a->preview_width, *rig, &run);
      if (!started.ok()) return fail(started.status());
      view = *started;
    }
    run.on_status = [writer, view](const recorder::RecordStatus& st) {
      std::cerr << st.ToLine() << std::endl;
      const int64_t t = recorder::HostNowNs();
      const formats::ros2::DiagnosticArray d = st.ToDiagnostics(t);
      if (view) view->Diagnostics(t, d);
      if (recorder::RecordWriter* w = writer->load()) w->PushResult(512, [t, d](formats::LogWriter* lw) { return lw->WriteDiagnostics(t, d); });
    };
    LogInfo("recording into {}.partial{}", a->out, a->duration_s > 0 ? fmt::format(" for {} s", a->duration_s) : std::string(" (Ctrl-C stops)"));
    Result<recorder::RecordSummary> r = recorder::Record(o, *rig, std::move(*sources), run);
    if (!r.ok()) return fail(r.status());
    std::cout << r->ToText();
    if (view) {
      const viewer::StreamStats v = view->stats();
      std::cout << fmt::format("view: {} client connection(s); {} messages sent, {} dropped for slow clients; {} camera previews\n", v.server.connections,
                               v.server.sent, v.server.dropped_slow + v.server.dropped_outbox, v.previews);
    }
    if (!r->stopped.empty()) *exit_code = 2;
  });
  RegisterDevicesCommand(app);
}

}  // namespace omni::apps
