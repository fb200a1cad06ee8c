"""Page-numbered lists: ``?page=2&page_size=200`` (50 by default, at most 1,000).

A ``page_size`` above the maximum is refused (400), never cut silently to the maximum: a
client counting on 5,000 rows would otherwise take the first 1,000 for the whole list.
"""

from rest_framework.exceptions import ValidationError
from rest_framework.pagination import PageNumberPagination


class Pagination(PageNumberPagination):
    page_size = 50
    page_size_query_param = "page_size"
    max_page_size = 1000
    invalid_page_message = "There is no page {page_number}: {message}"

    def get_page_size(self, request):
        raw = request.query_params.get(self.page_size_query_param, "").strip()
        if not raw:
            return self.page_size
        try:
            size = int(raw)
        except ValueError:
            size = 0
        if not 1 <= size <= self.max_page_size:
            raise ValidationError(
                {
                    self.page_size_query_param: [
                        f"expected a whole number from 1 to {self.max_page_size}; got "
                        f"{raw[:80]!r} (ask for the next pages with ?page=2, 3, ...)"
                    ]
                }
            )
        return size
