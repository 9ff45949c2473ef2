"""The technician's page (HTML, JavaScript, CSS), served by the status server; no CDN, no fonts
from elsewhere, so it works on a gallery network without the internet."""
