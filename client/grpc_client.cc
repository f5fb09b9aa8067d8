// GrpcClient: unary calls with a deadline and bearer token, and the client-streamed Train upload.
#include "client/grpc_client.h"

#include <algorithm>
#include <fstream>
#include <sstream>

#include <grpcpp/create_channel.h>
#include <grpcpp/security/credentials.h>
#include <grpcpp/support/channel_arguments.h>

#include "client/proto_convert.h"
#include "client/remote_status.h"

namespace fabloc::client {

namespace {

StatusOr<std::string> ReadTextFile(const std::string& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::NotFound(std::string(what) + " " + path + ": cannot open file");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return Status::Internal(std::string(what) + " " + path + ": read failed");
  return text.str();
}

}  // namespace

StatusOr<std::shared_ptr<grpc::Channel>> NewGrpcChannel(const ClientOptions& options,
                                                        int channel_index) {
  if (options.address.empty()) return Status::InvalidArgument("gRPC address is empty");
  grpc::ChannelArguments args;
  // A distinct argument value gives each channel its own subchannel, hence its own connection.
  args.SetInt("fabloc.channel_index", channel_index);
  args.SetInt(GRPC_ARG_MAX_RECEIVE_MESSAGE_LENGTH, 64 << 20);
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  if (options.tls) {
    grpc::SslCredentialsOptions ssl;
    if (!options.tls_ca_file.empty()) {
      StatusOr<std::string> roots = ReadTextFile(options.tls_ca_file, "TLS CA file");
      if (!roots.ok()) return roots.status();
      ssl.pem_root_certs = std::move(roots).value();
    }
    if (!options.tls_server_name.empty()) args.SetSslTargetNameOverride(options.tls_server_name);
    credentials = grpc::SslCredentials(ssl);
  } else {
    credentials = grpc::InsecureChannelCredentials();
  }
  return grpc::CreateCustomChannel(options.address, credentials, args);
}

void PrepareContext(const ClientOptions& options, std::chrono::milliseconds timeout,
                    grpc::ClientContext* context) {
  context->set_deadline(std::chrono::system_clock::now() + timeout);
  if (!options.token.empty()) context->AddMetadata("authorization", "Bearer " + options.token);
}

StatusOr<std::unique_ptr<GrpcClient>> GrpcClient::Create(const ClientOptions& options) {
  StatusOr<std::shared_ptr<grpc::Channel>> channel = NewGrpcChannel(options);
  if (!channel.ok()) return channel.status();
  return std::unique_ptr<GrpcClient>(new GrpcClient(options, std::move(channel).value()));
}

GrpcClient::GrpcClient(ClientOptions options, std::shared_ptr<grpc::Channel> channel)
    : options_(std::move(options)),
      channel_(std::move(channel)),
      stub_(fabloc::v1::Localizer::NewStub(channel_)) {}

StatusOr<fabloc::v1::LocalizeResponse> GrpcClient::Localize(
    const fabloc::v1::LocalizeRequest& request) {
  grpc::ClientContext context;
  PrepareContext(options_, options_.timeout, &context);
  fabloc::v1::LocalizeResponse response;
  Status status = FromGrpcStatus(stub_->Localize(&context, request, &response), options_.address);
  if (!status.ok()) return status;
  return response;
}

StatusOr<fabloc::v1::LocalizeBatchResponse> GrpcClient::LocalizeBatch(
    const fabloc::v1::LocalizeBatchRequest& request) {
  grpc::ClientContext context;
  PrepareContext(options_, options_.timeout, &context);
  fabloc::v1::LocalizeBatchResponse response;
  Status status = FromGrpcStatus(stub_->LocalizeBatch(&context, request, &response), options_.address);
  if (!status.ok()) return status;
  return response;
}

StatusOr<fabloc::v1::TrainResponse> GrpcClient::Train(const TrainCall& call,
                                                      const std::vector<LabelledScan>& scans) {
  grpc::ClientContext context;
  PrepareContext(options_, options_.train_timeout, &context);
  fabloc::v1::TrainResponse response;
  std::unique_ptr<grpc::ClientWriter<fabloc::v1::TrainRequest>> writer =
      stub_->Train(&context, &response);

  fabloc::v1::TrainRequest header;
  header.mutable_header()->set_site(call.site);
  *header.mutable_header()->mutable_options() = call.options;
  bool open = writer->Write(header);
  const size_t batch = std::max<size_t>(call.batch_size, 1);
  size_t sent = 0;
  if (call.progress) call.progress(0, scans.size());
  while (open && sent < scans.size()) {
    fabloc::v1::TrainRequest message;
    const size_t end = std::min(scans.size(), sent + batch);
    message.mutable_scans()->Reserve(static_cast<int>(end - sent));
    for (size_t i = sent; i < end; ++i) ToProto(scans[i], message.add_scans());
    open = writer->Write(message);
    if (open) {
      sent = end;
      if (call.progress) call.progress(sent, scans.size());
    }
  }
  // A failed Write means the server ended the call early; Finish carries its reason.
  if (open) writer->WritesDone();
  Status status = FromGrpcStatus(writer->Finish(), options_.address);
  if (!status.ok()) return status;
  return response;
}

StatusOr<fabloc::v1::ListSitesResponse> GrpcClient::ListSites() {
  grpc::ClientContext context;
  PrepareContext(options_, options_.timeout, &context);
  fabloc::v1::ListSitesResponse response;
  Status status = FromGrpcStatus(
      stub_->ListSites(&context, fabloc::v1::ListSitesRequest(), &response), options_.address);
  if (!status.ok()) return status;
  return response;
}

StatusOr<fabloc::v1::Site> GrpcClient::GetSite(const std::string& site) {
  grpc::ClientContext context;
  PrepareContext(options_, options_.timeout, &context);
  fabloc::v1::GetSiteRequest request;
  request.set_site(site);
  fabloc::v1::Site response;
  Status status = FromGrpcStatus(stub_->GetSite(&context, request, &response), options_.address);
  if (!status.ok()) return status;
  return response;
}

Status GrpcClient::DeleteSite(const std::string& site) {
  grpc::ClientContext context;
  PrepareContext(options_, options_.timeout, &context);
  fabloc::v1::DeleteSiteRequest request;
  request.set_site(site);
  fabloc::v1::DeleteSiteResponse response;
  return FromGrpcStatus(stub_->DeleteSite(&context, request, &response), options_.address);
}

}  // namespace fabloc::client
